"""The modules a ``porpoise`` subcommand's process never needs, and must not pay for.

Read by ``hil/__main__.py`` before anything else is imported, and by the runner's forked
processes (:mod:`hil.run.node_fork`), which start from an interpreter that has not imported
them either: standard library only.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator, Sequence
from types import MappingProxyType

NOT_IMPORTED = MappingProxyType({
    "ecu": ("asammdf", "scipy"),
    "plant": ("asammdf",),
})
"""Modules a node process never needs and must not pay for, by subcommand.

Each import costs seconds inside the emulated VM, for every node process. python-can
imports asammdf (if installed) at ``import can``, for ``.mf4`` logs only: the nodes log
nothing. numba's cache load imports ``numba.np.linalg``, which asks scipy for its BLAS
flavour (scipy.linalg: 0.5 s here, 10 s of CPU in the VM); the ECU's compiled code uses no
BLAS and the ECU never designs or discretises (the modules that do import scipy inside
their functions), while the plant needs scipy (optimize, interpolate). A ``None`` entry in
``sys.modules`` makes the import fail as if the module were not installed
(tests/test_ecu_start.py runs the ECU's paths so).
"""


def not_imported(argv: Sequence[str]) -> tuple[str, ...]:
    """:data:`NOT_IMPORTED` of the subcommand ``argv[0]`` (the laser ECU too: it reads the
    shipped laser firmware and designs nothing)."""
    return NOT_IMPORTED.get(argv[0], ()) if argv else ()


def block_for(argv: Sequence[str]) -> None:
    """Make every module :func:`not_imported` names for the command line ``argv`` (the
    subcommand first) fail to import, as if it were not installed (unless it is imported
    already)."""
    for name in not_imported(argv):
        sys.modules.setdefault(name, None)  # type: ignore[arg-type]


@contextlib.contextmanager
def blocked(argv: Sequence[str]) -> Iterator[None]:
    """:func:`block_for` ``argv`` within the ``with`` only (the runner, while it imports the
    ECU's modules before forking it: numba's import would import scipy, for nothing)."""
    added = [name for name in not_imported(argv) if name not in sys.modules]
    block_for(argv)
    try:
        yield
    finally:
        for name in added:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]
