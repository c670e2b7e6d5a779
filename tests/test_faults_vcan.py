"""The fault layer over a real SocketCAN vcan0 (the kernel's CAN stack, in the throwaway VM
where this kernel has no CAN): the same harness and verdict as on the virtual bus.

One fault only (its run is ~13 000 cycles, minutes under emulation); the whole suite runs on
vcan0 with ``porpoise faults --interface socketcan`` (docs/faults.md).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.vcan


@pytest.mark.usefixtures("vcan_available")
def test_a_fault_over_vcan0_is_judged_as_on_the_virtual_bus(tmp_path):
    r = subprocess.run([sys.executable, "-m", "hil", "faults", "--channel", "vcan0",
                        "--only", "corrupt-crc:2,duration=40", "--out", str(tmp_path),
                        "--json", "--timeout", "1500"],
                       cwd=ROOT, capture_output=True, text=True, timeout=1700)
    assert r.returncode == 0, r.stderr[-4000:]
    rep = json.loads((tmp_path / "summary.json").read_text())
    assert (rep["interface"], rep["channel"], rep["survived"]) == ("socketcan", "vcan0", True)
    [fault] = rep["faults"]
    assert fault["name"] == "corrupt-crc:2,duration=40" and fault["reached_state"] == "DEGRADED"
    assert fault["accounted"] and fault["recovered"] and fault["detect_cycles"] == 0
    log = Path(fault["log"])
    assert log.exists() and log.stat().st_size > 10_000
