import os

import pytest

# tests/pure runs only through tests/test_controller.py, in a subprocess with numba disabled
collect_ignore = [] if os.environ.get("NUMBA_DISABLE_JIT") == "1" else ["pure"]


@pytest.fixture(scope="session")
def study_checks():
    """The study's headline figures, recomputed once per test session (about 3 s)."""
    from hil.reproduce import run_checks

    return {c.name: c for c in run_checks()}


@pytest.fixture
def vcan_available():
    """Skip unless vcan0 exists, we are root (to create it), or the VM tools are there."""
    import subprocess
    from pathlib import Path

    if Path("/sys/class/net/vcan0").exists() or os.geteuid() == 0:
        return
    script = Path(__file__).resolve().parents[1] / "scripts" / "vcan-vm.sh"
    check = subprocess.run(["bash", str(script), "--check"], capture_output=True, text=True)
    if check.returncode != 0:
        pytest.skip("no vcan0, not root, and the VM tools are missing: "
                    + check.stderr.strip()[-300:])
