"""Run one file of ``tests/pure`` as its own pytest session with numba disabled (the
firmware's source as plain Python on Python ints: nothing wraps) and check it passed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def assert_pure_file_passes(relative: str) -> None:
    """``relative`` (e.g. ``tests/pure/test_mimo_on_python_ints.py``) under
    ``NUMBA_DISABLE_JIT=1``: exit 0, some test passed, none failed."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    p = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", relative],
                       cwd=ROOT, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    assert " passed" in p.stdout and "failed" not in p.stdout
