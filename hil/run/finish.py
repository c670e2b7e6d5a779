"""What a HIL run does after its loop: the co-simulation check, the open loop, the plot.

None of it needs the bus. The loop (where vcan0 is: the host, or the emulated VM, where
Python runs about 16 times slower) writes its traces and its loop summary into the run
folder (:func:`save_loop`); :func:`finish_run` then runs wherever is fastest, the host
after the VM has returned, and completes ``summary.json``:

* ``bit_identical_to_cosim``: every actuator command of the HIL run against the in-process
  co-simulation of the same scenario and calibration (lockstep only);
* ``open_loop_min_floor_height_m`` and ``plot.png``: the passive car on the same scenario.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.errors import HilError

if TYPE_CHECKING:
    from firmware_model.calibration import Calibration
    from firmware_model.schedule_cal import ScheduledCalibration
    from hil.loop.simulation import SimConfig, SimResult
    from hil.nodes.plant import PlantRunReport

TRACES = "traces.npz"
SUMMARY = "summary.json"
_ARRAYS = ("t_s", "floor_height_m", "sprung_accel_mps2", "force_n", "floor_cl", "stalled",
           "speed_mps", "tyre_force_n", "acc_counts", "pot_counts")


class RunFolderError(HilError):
    """A run folder lacks what its loop should have written."""


def save_loop(out: Path, *, report: PlantRunReport, summary: dict[str, Any]) -> None:
    """The loop's traces (every array of its result, and the commands) and its summary."""
    r = report.result
    np.savez_compressed(out / TRACES, commands=report.commands,
                        ground_impacts=r.ground_impacts,
                        start_speed_used_mps=r.start_speed_used_mps,
                        **{name: getattr(r, name) for name in _ARRAYS})
    write_summary(out, summary)


def write_summary(out: Path, summary: dict[str, Any]) -> None:
    """``summary.json`` (strict JSON: no NaN)."""
    (out / SUMMARY).write_text(json.dumps(summary, indent=2, allow_nan=False))


def read_summary(out: Path) -> dict[str, Any]:
    """``summary.json`` of a run folder."""
    path = out / SUMMARY
    if not path.is_file():
        raise RunFolderError(f"expected {path} from the run's loop, found none")
    return dict(json.loads(path.read_text()))


def load_loop(out: Path, *, config: SimConfig) -> tuple[SimResult, np.ndarray]:
    """The HIL result and the command counts saved by :func:`save_loop`."""
    from hil.loop.metrics import compute_metrics
    from hil.loop.simulation import SimResult

    path = out / TRACES
    if not path.is_file():
        raise RunFolderError(f"expected {path} from the run's loop, found none")
    with np.load(path) as z:
        arrays = {name: z[name] for name in _ARRAYS}
        commands, impacts = z["commands"], int(z["ground_impacts"])
        v_used = float(z["start_speed_used_mps"])
    metrics = compute_metrics(
        t_s=arrays["t_s"], floor_height_m=arrays["floor_height_m"],
        sprung_accel_mps2=arrays["sprung_accel_mps2"], force_n=arrays["force_n"],
        floor_cl=arrays["floor_cl"], stalled=arrays["stalled"],
        tyre_force_n=arrays["tyre_force_n"], hold_s=config.pre_roll_s,
        z_stall_m=config.plant.aero.z_stall_m, cl_max=config.plant.aero.cl_max,
        g=config.plant.car.g, ground_impacts=impacts)
    result = SimResult(config=config, commands=commands.astype(float), ground_impacts=impacts,
                       start_speed_used_mps=v_used, metrics=metrics, **arrays)
    return result, commands


def finish_run(out: Path, *, config: SimConfig, calibration: Calibration,
               progress: Callable[[str], None],
               schedule: ScheduledCalibration | None = None) -> dict[str, Any]:
    """Complete the run folder ``out``; return its whole summary (a scheduled run's
    co-simulation on ``schedule``).

    ``summary["phases_s"]["after"]`` gets the time this took.
    """
    from hil.logs.retime import sim_time_log
    from hil.loop.simulation import simulate
    from hil.nodes.session import compare_with_cosim, cosim_reference
    from hil.plots import plot_runs

    t0 = time.perf_counter()
    summary = read_summary(out)
    hil, commands = load_loop(out, config=config)
    if summary["mode"] == "lockstep":
        progress("co-simulation of the same run, for the bit-identity check")
        cmp = compare_with_cosim(commands, cosim_reference(config, calibration=calibration,
                                                           schedule=schedule))
        summary["bit_identical_to_cosim"] = cmp.bit_identical
        summary["cosim_comparison"] = cmp.as_dict()
        summary.update(sim_time_log(out, summary, progress=progress))  # log_sim_time
    else:
        summary["bit_identical_to_cosim"] = None  # realtime runs are not deterministic
    progress("open loop of the same scenario, for the plots")
    ol = simulate(replace(config, closed_loop=False, schedule_kmh=()))
    summary["open_loop_min_floor_height_m"] = ol.metrics.min_floor_height_m
    summary["plot"] = str(plot_runs([("closed loop (HIL)", hil), ("open loop", ol)],
                                    out / "plot.png",
                                    title=f"{config.profile.description}: HIL "
                                          f"{summary['mode']} vs open loop"))
    summary.setdefault("phases_s", {})["after"] = time.perf_counter() - t0
    write_summary(out, summary)
    return summary
