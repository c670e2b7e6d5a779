import os

import pytest
from hypothesis import settings

# A property's first example may compile numba code (a clean clone has a cold cache), so
# no per-example deadline: speed is checked by `make bench`, never by a timed test.
settings.register_profile("porpoise", deadline=None)
settings.load_profile("porpoise")

# tests/pure runs only through tests/test_controller.py and tests/test_mimo_step.py, in a
# subprocess with numba disabled
collect_ignore = [] if os.environ.get("NUMBA_DISABLE_JIT") == "1" else ["pure"]


@pytest.fixture(scope="session")
def study_checks():
    """The study's headline figures, recomputed once per test session (about 3 s)."""
    from hil.study.reproduce import run_checks

    return {c.name: c for c in run_checks()}


@pytest.fixture(scope="session")
def vcan_session(tmp_path_factory):
    """Every step of tests/vcan_session.py, run once where vcan0 is up (one VM boot here).

    The route is chosen, and the VM made ready, by the door every command takes
    (hil/vcan/door.py): the VM's user part installs itself for any user; a user who lacks a
    system package gets the door's one ``sudo`` line as this fixture's error (``make test``
    stops on it before anything, ``make vcan-ready``), never a skip.
    """
    import sys

    from vcan_session import ROOT, VcanSession, finish_on_host, guest_script

    from hil.vcan import door as vcan
    from hil.vcan import vm_run

    said: list[str] = []
    door = vcan.open_door("vcan0", policy=vcan.VmPolicy.AUTO, progress=said.append)
    from hil.bench.bus.c_pingpong import build_c_pingpong
    from hil.run.c_ecu_process import c_ecu_executable

    out = tmp_path_factory.mktemp("vcan")
    (out / "session.sh").write_text(guest_script(out))
    env = {"MPLCONFIGDIR": str(out / ".mpl"),
           "C_PINGPONG": str(build_c_pingpong())}  # built here: the guest's tree is read-only
    c_ecu_executable()  # in the build cache, where the guest's `porpoise ecu --impl c` finds it
    _, done = vm_run.run_where_vcan(
        ["bash", str(out / "session.sh")], channel="vcan0", policy=vcan.VmPolicy.AUTO,
        rwdirs=[out], env=env, timeout_s=3600,
        progress=said.append, cwd=ROOT, capture=True)
    assert done.returncode == 0, done.stderr[-4000:]
    finish_on_host(out)
    sys.stderr.write(f"vcan session: {door.route.value} ({door.reason})\n")
    return VcanSession(out=out, route=door.route.value)
