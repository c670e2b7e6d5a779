"""Lockstep logs in simulated time (hil/logs/retime.py, ``porpoise log retime``) of runs
recorded here: a lockstep and a realtime run of the two nodes on python-can's virtual bus,
recorded by :class:`can.Logger`; read back by python-can, decoded by cantools, replayed.
"""

import json
import subprocess
import sys
from itertools import pairwise
from pathlib import Path

import can
import numpy as np
import pytest
from retime_logs import CODEC, DB, by_id, read, synthetic, us

from can_dbc import Frame
from can_dbc.database import message
from firmware_model.calibration import shipped_calibration
from hil.cli import main
from hil.frames.run_control import LoopMode
from hil.logger.bus_log import BusLog
from hil.logs.replay import replay
from hil.logs.retime import NotLockstepError, retime, sim_time_log
from hil.loop.simulation import ControllerKind, SimConfig
from hil.nodes.session import run_pair
from plant_sim.scenarios import parse_scenario

CAL = shipped_calibration()
DBC_PATH = Path(__file__).resolve().parents[1] / "can_dbc" / "porpoise.dbc"


def _recorded(path, config, mode):
    channel = f"retime-{mode.name.lower()}"
    with can.Bus(interface="virtual", channel=channel) as bus:
        log = BusLog(bus=bus, path=path)
        try:
            report, _ = run_pair(config, calibration=CAL, channel=channel, mode=mode)
        finally:
            log.stop()
    return report


CFG = SimConfig(profile=parse_scenario("barcelona-straight"), hold_s=0.0, duration_s=0.3,
                controller=ControllerKind.FIXED)


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory):
    """A lockstep run's log (3000 cycles) and its report."""
    path = tmp_path_factory.mktemp("lockstep") / "can.log"
    return path, _recorded(path, CFG, LoopMode.LOCKSTEP)


@pytest.fixture(scope="module")
def retimed(lockstep, tmp_path_factory):
    out = tmp_path_factory.mktemp("retimed") / "can-sim.log"
    return out, retime(lockstep[0], out=out)


# -- logs ---------------------------------------------------------------------------------------

def test_a_retimed_lockstep_log_has_exact_periods(lockstep, retimed):
    original, new = read(lockstep[0]), read(retimed[0])
    assert retimed[1].frames == len(new) == len(original) and retimed[1].cycles == 3000
    sensors = us(by_id(new, Frame.SENSOR_DATA))
    assert set(np.diff(sensors)) == {100}
    assert np.median(np.diff(us(by_id(original, Frame.SENSOR_DATA)))) != 100
    t0 = sensors[0]
    for frame, signal in ((Frame.ACTUATOR_CMD, "ActuatorCmd_CycleEcho"),
                          (Frame.PLANT_TRUTH, "PlantTruth_CycleIndex")):
        msg = message(DB, frame)  # cantools: the cycle each frame names, against its time
        named = [msg.decode(bytes(m.data))[signal] for m in by_id(new, frame)]
        at = [(t - t0) // 100 for t in us(by_id(new, frame))]
        assert at == named, frame
        # rank 1 to 3 after the SensorData: before the answer or the PlantTruth may come the
        # other one and the EcuStatus that followed the previous answer (its ECU thread
        # raced past by the plant's, as on a real bus), so each period is within +-2 us
        periods = set(np.diff(us(by_id(new, frame))))
        nominal = 100 if frame is Frame.ACTUATOR_CMD else 1000
        assert periods <= set(range(nominal - 2, nominal + 3)), frame
    last = max(i for i, m in enumerate(new) if m.arbitration_id == CODEC.sensor_id)
    tail = len(new) - 1 - last  # the last answer, STOP, EcuStatus: 1 us apart
    assert round(retimed[1].span_after_s * 1e6) == 2 * 100 + sensors[-1] - t0 + tail


def test_retiming_keeps_each_frame_but_its_time(lockstep, retimed):
    def without_time(m):
        return (m.arbitration_id, bytes(m.data), m.channel, m.is_rx, m.is_extended_id,
                m.is_remote_frame, m.is_error_frame, m.is_fd, m.dlc)

    original, new = read(lockstep[0]), read(retimed[0])
    assert [without_time(m) for m in new] == [without_time(m) for m in original]
    times = us(new)
    assert all(b > a for a, b in pairwise(times))
    start, ident, first = new[:3]
    assert us([ident])[0] - us([start])[0] == 100 and us([first])[0] - us([ident])[0] == 100
    assert first.arbitration_id == CODEC.sensor_id


def test_a_retimed_log_retimes_to_itself(retimed, tmp_path):
    again = retime(retimed[0], out=tmp_path / "again.log")
    assert (tmp_path / "again.log").read_bytes() == retimed[0].read_bytes()
    assert again.span_before_s == again.span_after_s == retimed[1].span_after_s


def test_cantools_decodes_the_retimed_log(retimed):
    out = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                          str(DBC_PATH)], stdin=retimed[0].open(), capture_output=True,
                         text=True, check=True).stdout.splitlines()
    sensors = [ln for ln in out if " SensorData(" in ln]
    assert len(out) == retimed[1].frames and len(sensors) == 3000
    assert all(f"SensorData_CycleIndex: {k}," in ln for k, ln in enumerate(sensors))


PLOT = r"""
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import cantools
sys.argv = ["cantools", "plot", *sys.argv[1:]]
try:
    cantools._main()
finally:
    print([ax.get_ylabel() for ax in plt.gcf().axes])
"""


def test_the_documented_plot_draws_height_and_force_on_two_axes(retimed, tmp_path):
    root = DBC_PATH.parents[1]
    doc = (root / "docs" / "can-logs.md").read_text()
    signals = ["PlantTruth_FloorHeight", "-", "ActuatorCmd_Force"]
    style = "docs/img/cantools-plot.mplstyle"
    assert " ".join(signals) in doc and style in doc and "img/can-sim-plot.png" in doc
    assert (root / "docs" / "img" / "can-sim-plot.png").stat().st_size < 200_000
    png = tmp_path / "plot.png"
    p = subprocess.run([sys.executable, "-c", PLOT, "--style", str(root / style),
                        "--output-file", str(png), str(DBC_PATH), *signals],
                       stdin=retimed[0].open(), capture_output=True, text=True, check=True)
    assert p.stdout.splitlines()[-1] == str(["PlantTruth_FloorHeight", "ActuatorCmd_Force"])
    assert png.stat().st_size > 10_000


def test_a_log_and_its_retimed_copy_replay_alike(lockstep, retimed, capsys):
    a, b = (replay(p, calibration=CAL).as_dict() for p in (lockstep[0], retimed[0]))
    assert a.pop("log") != b.pop("log") and a == b and a["mismatches"] == 0
    assert main(["replay", str(retimed[0]), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["complete"] is True


@pytest.mark.parametrize("ext", [".asc", ".blf", ".log.gz"])
def test_the_output_extension_picks_the_writer(retimed, tmp_path, ext):
    out = tmp_path / f"sim{ext}"
    retime(retimed[0], out=out)
    sensors = by_id(read(out), Frame.SENSOR_DATA)
    assert len(sensors) == 3000 and set(np.diff(us(sensors))) == {100}


def test_a_realtime_log_is_refused(tmp_path, capsys):
    path = tmp_path / "realtime.log"
    _recorded(path, SimConfig(profile=CFG.profile, hold_s=0.0, duration_s=0.05,
                              controller=ControllerKind.FIXED), LoopMode.REALTIME)
    with pytest.raises(NotLockstepError, match="START of mode REALTIME"):
        retime(path, out=tmp_path / "out.log")
    assert main(["log", "retime", str(path), "--out", str(tmp_path / "o.log")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "expected a lockstep run" in err


# -- the command line and the HIL run's folder ----------------------------------------------------

def test_the_command_reports_frames_cycles_and_spans(lockstep, tmp_path, capsys):
    out = tmp_path / "cli.log"
    assert main(["log", "retime", str(lockstep[0]), "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["frames"] == len(out.read_text().splitlines()) and rep["cycles"] == 3000
    assert rep["period_us"] == 100  # 3000 cycles in simulated time, whatever the recording's
    period_s = rep["period_us"] * 1e-6
    assert rep["span_after_s"] == pytest.approx(rep["cycles"] * period_s, abs=2 * period_s)
    assert rep["span_after_s"] != rep["span_before_s"]
    assert main(["log", "retime", str(out), "--out", str(out)]) == 2
    assert "expected a new file" in capsys.readouterr().err
    assert main(["log"]) == 2 and "expected an action: retime" in capsys.readouterr().err


def test_a_run_folder_gets_its_log_in_simulated_time(lockstep, tmp_path):
    from hil.run.finish import finish_run, save_loop

    path, report = lockstep
    (tmp_path / "can.log").write_bytes(path.read_bytes())
    assert sim_time_log(tmp_path, {"mode": "lockstep"}, progress=print) == {}
    save_loop(tmp_path, report=report, summary={
        "mode": "lockstep", "phases_s": {"loop": 1.0},
        "log": "/guest/run/can.log"})  # where the VM wrote it: found in the run folder
    said = []
    s = finish_run(tmp_path, config=CFG, calibration=CAL, progress=said.append)
    assert s["bit_identical_to_cosim"] is True
    assert s["log_sim_time"] == str(tmp_path / "can-sim.log") and any("can-sim" in m for m in said)
    sensors = by_id(read(tmp_path / "can-sim.log"), Frame.SENSOR_DATA)
    assert set(np.diff(us(sensors))) == {100}


def test_a_log_that_is_not_lockstep_after_all_is_reported_not_raised(tmp_path):
    """An answer after the plant moved on (seen in the VM: a first compile outlasted the
    reply timeout): the run's finish still reports, with why there is no simulated time."""
    log = synthetic(tmp_path / "can.log", first=0, cycles=50, lag=1)
    said: list[str] = []
    got = sim_time_log(tmp_path, {"log": str(log)}, progress=said.append)
    assert got["log_sim_time"] is None
    assert "a realtime run's log has no simulated time" in str(got["log_sim_time_error"])
    assert any(m.startswith("no log in simulated time") for m in said)
