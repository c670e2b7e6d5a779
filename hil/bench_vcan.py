"""``hil_vs_pingpong``: the HIL's lockstep rate against a bare python-can ping-pong.

Both run over the same vcan0 in the same VM boot (``scripts/vcan-vm.sh``; on a kernel with
vcan, on the host): ``scripts/vcan_smoke.py`` (request/response round trips between two
processes, python-can only), then a lockstep ``porpoise hil`` run, then the ping-pong again.
The ratio is the HIL's cycles per second over the mean of the two ping-pong rates: how much
of the bus round trip the ECU and the plant leave unused (goal >= 0.7).

The guest side is ``python -m hil.bench_vcan --guest DIR``: it imports only the standard
library (every import costs seconds under emulation) and writes ``DIR/result.json``.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "scripts" / "vcan_smoke.py"
HIL_RUN = ("barcelona-straight", 0.8, 0.2)  # scenario, hold, duration: 10 000 cycles
PINGPONG_ROUND_TRIPS = 2000
GOAL = 0.7


def _pingpong(folder: Path, name: str) -> dict[str, Any]:
    out = folder / f"{name}.json"
    subprocess.run([sys.executable, "-B", str(SMOKE), "--count", str(PINGPONG_ROUND_TRIPS),
                    "--no-fd", "--json-out", str(out)], cwd=ROOT, check=False,
                   stdout=subprocess.DEVNULL)
    return json.loads(out.read_text()) if out.exists() else {"ok": False}


def _hil(folder: Path) -> dict[str, Any]:
    scenario, hold, duration = HIL_RUN
    cmd = [sys.executable, "-m", "hil", "hil", "--vm", "never", "--interface", "socketcan",
           "--channel", "vcan0", "--scenario", scenario, "--hold", str(hold),
           "--duration", str(duration), "--out", str(folder / "hil"), "--json",
           "--timeout", "1200"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, check=False, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        return {"ok": False, "error": r.stderr.strip()[-400:], "exit_code": r.returncode}
    s = json.loads(r.stdout.strip().splitlines()[-1])
    return {"ok": True, "cycles": s["cycles"], "cycles_per_s": s["cycles_per_s"],
            "loop_wall_s": s["wall_time_s"], "process_wall_s": wall,
            "bit_identical_to_cosim": s["bit_identical_to_cosim"],
            "ecu_rejected_frames": s["ecu_rejected_frames"]}


def _children_peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0


def guest(folder: Path) -> dict[str, Any]:
    """Inside the VM: ping-pong, HIL, ping-pong; the peak RSS of the largest process."""
    before = _pingpong(folder, "pingpong_before")
    rss_pingpong = _children_peak_rss_mb()
    hil = _hil(folder)
    hil["peak_rss_mb"] = _children_peak_rss_mb()  # the largest of hil, ecu, plant, candump
    after = _pingpong(folder, "pingpong_after")
    result = {"pingpong_before": before, "hil": hil, "pingpong_after": after,
              "pingpong_peak_rss_mb": rss_pingpong}
    (folder / "result.json").write_text(json.dumps(result, indent=1))
    return result


def summarise(raw: dict[str, Any]) -> dict[str, Any]:
    """The ratio and its inputs from the guest's ``result.json``."""
    rates = [p["round_trips_per_s"] for p in (raw["pingpong_before"], raw["pingpong_after"])
             if p.get("ok")]
    hil = raw["hil"]
    if not rates or not hil.get("ok"):
        why = hil.get("error") if not hil.get("ok") else "the ping-pong failed"
        return {"ratio": None, "reason": f"not measured: {why}", "raw": raw}
    pingpong = sum(rates) / len(rates)
    return {"ratio": hil["cycles_per_s"] / pingpong, "hil_cycles_per_s": hil["cycles_per_s"],
            "pingpong_round_trips_per_s": pingpong, "pingpong_runs": rates,
            "hil_cycles": hil["cycles"], "bit_identical": hil["bit_identical_to_cosim"],
            "peak_rss_mb": hil["peak_rss_mb"], "goal": GOAL, "reason": None}


def bench_hil_vs_pingpong(*, progress: Callable[[str], None],
                          timeout_s: float = 1800.0) -> dict[str, Any]:
    """Run :func:`guest` where vcan0 is up (the VM here); never raises for a failed run."""
    from hil.errors import HilError
    from hil.runner import numba_vm_cache, vm_command

    with tempfile.TemporaryDirectory(prefix="porpoise-bench-vcan-") as tmp:
        folder = Path(tmp)
        numba = numba_vm_cache()
        try:
            cmd = vm_command([sys.executable, "-m", "hil.bench_vcan", "--guest", str(folder)],
                             rwdirs=[folder, numba],
                             env={"NUMBA_CACHE_DIR": str(numba),
                                  "MPLCONFIGDIR": str(folder / ".mpl")},
                             timeout_s=timeout_s)
        except HilError as exc:
            return {"ratio": None, "reason": f"not measured: {exc}"}
        progress("hil_vs_pingpong: ping-pong, HIL run, ping-pong over vcan0 in the VM "
                 "(several minutes)")
        r = subprocess.run(cmd, cwd=ROOT, check=False, capture_output=True, text=True)
        result = folder / "result.json"
        if not result.exists():
            return {"ratio": None, "reason": f"not measured: the VM run exited with "
                    f"{r.returncode}: {r.stderr.strip()[-300:]}"}
        return summarise(json.loads(result.read_text()))


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.bench_vcan --guest DIR`` (what the VM runs)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--guest", required=True, type=Path, help="folder for result.json")
    args = p.parse_args(argv)
    sys.dont_write_bytecode = True  # the tree is read-only inside the VM
    guest(args.guest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
