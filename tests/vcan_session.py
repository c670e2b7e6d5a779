"""The one vcan0 of the ``vcan`` tests: every step below runs in one place, in one go.

Where this kernel has no CAN (these machines, and so CI) that place is one throwaway VM
boot, reached through the same door every command takes (:func:`hil.vcan.door.run_where_vcan`);
on a kernel with vcan it is the host. Each step is a shell snippet run in order inside that
place; it writes ``<name>.json`` (stdout), ``<name>.err``, ``<name>.rc`` and ``<name>.s``
(seconds since the session started) into the session folder. Commands inside run as a user
would run them: ``porpoise`` decides its own route there (vcan0 is up: the host's).

Later work adds its SocketCAN checks as steps here, not as VM boots of its own: a boot costs
20-40 s, and the guest's first imports and compiles a minute more.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLAYED_LINES = 6000  # the first ~2 800 cycles of the HIL run: ~10 s at the VM's timing


@dataclass(frozen=True)
class Step:
    """One command of the session; ``script`` may use ``$OUT`` (the folder), ``$PY``.

    ``finish_argv``: the step is this ``porpoise hil ... --finish caller`` run, whose run
    folder the session finishes on the host after the VM (as ``porpoise hil`` does after its
    own VM): the co-simulation check and the plots cost minutes under emulation.
    """

    name: str
    script: str
    finish_argv: str | None = None


PAUSE_S = 3.0

STARVED_ARGV = ("hil --interface socketcan --channel vcan0 --scenario barcelona-straight "
                "--hold 0.5 --duration 0.3 --out $OUT/starved --timeout 1200 --finish caller "
                "--log-rcvbuf 4096 --sensors acc,pot")

HIL_ARGV = ("hil --interface socketcan --channel vcan0 --scenario barcelona-straight "
            "--hold 1.5 --duration 0.2 --out $OUT/hil --timeout 1200 --finish caller "
            "--sensors acc,pot")
"""The study's design over vcan0 (the shipped laser design's runs: :data:`LASER_ARGV`,
:data:`LASER_C_ARGV`)."""
PYTHON_CAN_ARGV = (HIL_ARGV.replace("$OUT/hil ", "$OUT/hil-python-can ")
                   + " --frame-path python-can")
"""The same run on python-can's path: its log is compared with the raw path's, frame by
frame (tests/test_hil_vcan.py)."""
C_ECU_ARGV = HIL_ARGV.replace("$OUT/hil ", "$OUT/hil-c ") + " --ecu-impl c"
"""The same run with the C ECU executable (firmware/host/porpoise_ecu_node.c)."""
SCHED_ARGV = ("hil --interface socketcan --channel vcan0 --scenario ramp:195:205:0.3 "
              "--hold 1.1 --duration 0.3 --out $OUT/hil-sched --timeout 1200 --finish caller "
              "--schedule")
"""A run of the shipped speed schedule across its 200 km/h grid point (VehicleSpeed over
vcan0)."""
SCHED_C_ARGV = SCHED_ARGV.replace("$OUT/hil-sched ", "$OUT/hil-sched-c ") + " --ecu-impl c"
"""The same scheduled run with the C ECU executable (``--schedule``)."""
LASER_ARGV = ("hil --interface socketcan --channel vcan0 --scenario ramp:220:260:0.3 "
              "--hold 1.1 --duration 0.3 --out $OUT/{name} --timeout 1200 --finish caller "
              "--sensors acc,pot,laser --ecu-impl {impl}")
"""A laser run (LaserHeight over vcan0, the wire loops' laser) on an ECU implementation."""
LASER_ECU_IMPLS = ("model",)
"""The ECU implementations the laser runs on the wire loops over vcan0 (one step each,
:func:`laser_step`); the C ECU executable's laser run is :data:`LASER_C_ARGV`'s."""
LASER_C_ARGV = (HIL_ARGV.replace("$OUT/hil ", "$OUT/hil-laser-c ")
                .replace("--sensors acc,pot", "--sensors acc,pot,laser")
                + " --frame-path python-can --ecu-impl c")
"""The laser run with the C ECU executable (``--laser``), the plant on python-can's path (the
wire loops' laser is :data:`LASER_ARGV`'s)."""
LASER_FAULTS_ON_VCAN = ("laser-offset-jump",)
"""The laser fault run over vcan0 on the model ECU: readings refused as inputs
(LASER-DEGRADED by refusals, EcuLaser's refusal count over vcan0), judged as on the virtual
bus. With :data:`LASER_FAULTS_C_EXE_ON_VCAN` each kind of reaction the bus can change runs
over vcan0 once, on one of the two ECUs: each fault costs minutes under emulation, and every
laser fault runs on every ECU on the virtual bus (tests/test_faults_laser.py,
tests/test_faults_c_laser.py)."""
LASER_FAULTS_C_EXE_ON_VCAN = ("laser-frame-timeout",)
"""The laser fault run over vcan0 with the C ECU executable: the one whose reaction the bus
makes (its own socket loses the frames, then takes them out of sequence)."""


def laser_step(impl: str) -> tuple[str, str]:
    """The name and the ``porpoise hil`` arguments of the laser run on ``impl``."""
    name = f"hil-laser-{impl}"
    return name, LASER_ARGV.format(name=name, impl=impl)


C_PINGPONG_ROUND_TRIPS = 5000
VCAN_FAULT = "corrupt-crc:2,duration=40"
"""The fault run over vcan0, by the in-process ECU and by the C ECU executable."""
TX_PACKETS = "/sys/class/net/vcan0/statistics/tx_packets"

STEPS: tuple[Step, ...] = (
    Step("hil", f"$PY -m hil {HIL_ARGV}", finish_argv=HIL_ARGV),
    Step("hil-python-can", f"$PY -m hil {PYTHON_CAN_ARGV}", finish_argv=PYTHON_CAN_ARGV),
    Step("hil-c", f"$PY -m hil {C_ECU_ARGV}", finish_argv=C_ECU_ARGV),
    Step("hil-sched", f"$PY -m hil {SCHED_ARGV}", finish_argv=SCHED_ARGV),
    Step("hil-sched-c", f"$PY -m hil {SCHED_C_ARGV}", finish_argv=SCHED_C_ARGV),
    Step("c-pingpong", f'"$C_PINGPONG" vcan0 {C_PINGPONG_ROUND_TRIPS}'),
    # the run's log is written from the logger's capture by the finish (on the host after a
    # VM run): written here first, in the guest, for the play
    Step("play", f"$PY tests/{Path(__file__).name} --write-log $OUT/hil/latest && "
         f'head -n {PLAYED_LINES} "$(readlink -f $OUT/hil/latest)/can.log" '
         "> $OUT/short.log && $PY -m hil play $OUT/short.log --interface socketcan "
         "--channel vcan0 --player canplayer --json"),
    *(Step(name, f"$PY -m hil {argv}", finish_argv=argv)
      for name, argv in map(laser_step, LASER_ECU_IMPLS)),
    Step("hil-laser-c", f"$PY -m hil {LASER_C_ARGV}", finish_argv=LASER_C_ARGV),
    Step("faults", f"$PY -m hil faults --channel vcan0 --only {VCAN_FAULT} "
         "--out $OUT/faults --json --timeout 1500"),
    Step("faults-laser", "$PY -m hil faults --channel vcan0 "
         + " ".join(f"--only {f}" for f in LASER_FAULTS_ON_VCAN)
         + " --out $OUT/faults-laser --json --timeout 2400"),
    # the laser faults with the C ECU executable on vcan0, its own socket (--laser)
    Step("faults-laser-c-exe", "$PY -m hil faults --channel vcan0 --ecu c-exe "
         + " ".join(f"--only {f}" for f in LASER_FAULTS_C_EXE_ON_VCAN)
         + " --out $OUT/faults-laser-c-exe --json --timeout 2400"),
    # the same fault with the C ECU executable as its own process (hil/faults/external_ecu.py)
    Step("faults-c-exe", f"$PY -m hil faults --channel vcan0 --ecu c-exe --only {VCAN_FAULT} "
         "--out $OUT/faults-c-exe --json --timeout 1500"),
    # a logger with a tiny receive buffer, stopped for 3 s once the loop runs (vcan0 has
    # carried 2 000 more frames): it must lose frames, and the run must say its log is
    # incomplete
    Step("starved", f"base=$(cat {TX_PACKETS}); $PY -m hil {STARVED_ARGV} & pid=$!; "
         f"until [ $(cat {TX_PACKETS}) -gt $((base + 2000)) ]; do sleep 0.2; done; "
         f"$PY tests/{Path(__file__).name} --pause-logger {PAUSE_S}; wait $pid"),
)


def write_run_log(run_dir: Path) -> bool:
    """Write a run folder's log from the capture its logger kept, as the finish does."""
    from hil.logger.logger import write_log
    from hil.run.finish import read_summary

    run_dir = run_dir.resolve()
    s = read_summary(run_dir)
    return write_log(run_dir / Path(s["log"]).name, channel=s["channel"], frames=s["log_frames"])


def pause_logger(seconds: float) -> int:
    """SIGSTOP every ``hil.logger.logger`` process for ``seconds``, then SIGCONT (no procps in a
    minimal Debian, so not pkill); how many were paused."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and b"hil.logger.logger" in (proc / "cmdline").read_bytes():
                pids.append(int(proc.name))
        except OSError:
            continue  # it ended meanwhile
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)
    time.sleep(seconds)
    for pid in pids:
        os.kill(pid, signal.SIGCONT)
    return len(pids)


def guest_script(out: Path, steps: tuple[Step, ...] = STEPS) -> str:
    """The shell script that runs every step and records its outcome."""
    lines = ["set -u", f"cd {shlex.quote(str(ROOT))}", f"OUT={shlex.quote(str(out))}",
             f"PY={shlex.quote(sys.executable)}", "export OUT PY"]
    for s in steps:
        lines += [f"( {s.script} ) > $OUT/{s.name}.json 2> $OUT/{s.name}.err",
                  f"echo $? > $OUT/{s.name}.rc", f"echo $SECONDS > $OUT/{s.name}.s"]
    return "\n".join(lines) + "\n"


def finish_on_host(out: Path, steps: tuple[Step, ...] = STEPS) -> None:
    """Finish each ``finish_argv`` step's run folder here; its summary is its JSON."""
    from hil.cli import build_parser
    from hil.run.hil_run import finish_here

    for s in steps:
        if s.finish_argv is None or (out / f"{s.name}.rc").read_text().strip() != "0":
            continue
        argv = shlex.split(s.finish_argv.replace("$OUT", str(out)))
        args = build_parser().parse_args(argv)
        with (out / f"{s.name}.err").open("a") as err:
            summary = finish_here(args, (Path(args.out) / "latest").resolve(),
                                  lambda m, err=err: err.write(f"  .. host: {m}\n"))
        (out / f"{s.name}.json").write_text(json.dumps(summary) + "\n")


@dataclass(frozen=True)
class VcanSession:
    """The session folder, the route its vcan0 came by, and each step's outcome."""

    out: Path
    route: str

    def rc(self, name: str) -> int:
        """A step's exit code (the step must have run)."""
        return int((self.out / f"{name}.rc").read_text())

    def stderr(self, name: str) -> str:
        """A step's stderr."""
        return (self.out / f"{name}.err").read_text()

    def report(self, name: str) -> dict:
        """The JSON object a step printed last; fails with its stderr if the step failed."""
        assert self.rc(name) == 0, self.stderr(name)[-4000:]
        return json.loads((self.out / f"{name}.json").read_text().strip().splitlines()[-1])

    def seconds(self, name: str) -> int:
        """Seconds from the session's start to the end of a step."""
        return int((self.out / f"{name}.s").read_text())


if __name__ == "__main__":  # guest steps: --pause-logger S (starved), --write-log RUN_DIR (play)
    assert sys.argv[1:2] in (["--pause-logger"], ["--write-log"]), sys.argv
    if sys.argv[1] == "--write-log":
        sys.exit(0 if write_run_log(Path(sys.argv[2])) else 1)
    sys.exit(0 if pause_logger(float(sys.argv[2])) else 1)
