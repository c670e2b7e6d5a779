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
    "hil": ("asammdf",),  # the runner: unless its --log is an .mf4 (:data:`MF4_LOG`)
})
"""Modules a node process, or the HIL runner, never needs and must not pay for, by
subcommand.

Each import costs seconds inside the emulated VM, for every node process. python-can
imports asammdf (if installed) at ``import can`` (cantools imports python-can), for ``.mf4``
logs only, and asammdf imports pandas: measured in the VM, ``import can`` took 30.6 s with
asammdf and 5.4 s without (0.75 and 0.14 s on the host). The nodes log nothing; the runner
(``porpoise hil``) needs asammdf only for an ``.mf4`` log.
numba's cache load imports ``numba.np.linalg``, which asks scipy for its BLAS flavour
(scipy.linalg: 0.5 s here, 10 s of CPU in the VM); the ECU's compiled code uses no BLAS and
the ECU never designs or discretises (the modules that do import scipy inside their
functions). The plant imports scipy only where it computes its inputs (the equilibrium, a
lap's resampling: the VM's plant is handed them by the host, :mod:`hil.config.plant_inputs`)
and blocks numba's probe around its build (:data:`NUMBA_BLAS_PROBE`). A ``None`` entry in
``sys.modules`` makes the import fail as if the module were not installed
(tests/test_ecu_start.py runs the ECU's paths so).
"""


NUMBA_BLAS_PROBE = ("scipy", "scipy.linalg")
"""What numba's first cache load asks for (its BLAS flavour, :mod:`numba.np.linalg`) and no
node's compiled code uses: blocked around a node's build (:func:`blocked_modules`), so
that the load costs no scipy.linalg (10 s of CPU in the VM). ``import numba`` itself
imports scipy's package for a version check: cheap, and left alone."""

MF4_LOG = ".mf4"
"""The log format that needs asammdf (python-can's MF4 reader and writer)."""


def not_imported(argv: Sequence[str]) -> tuple[str, ...]:
    """:data:`NOT_IMPORTED` of the subcommand ``argv[0]`` (the laser ECU too: it reads the
    shipped laser firmware and designs nothing); nothing for a command line that names an
    ``.mf4`` file anywhere (``porpoise hil --log run.mf4``)."""
    if not argv:
        return ()
    if any(arg.lower().endswith(MF4_LOG) for arg in argv):
        return ()
    return NOT_IMPORTED.get(argv[0], ())


def block_for(argv: Sequence[str]) -> None:
    """Make every module :func:`not_imported` names for the command line ``argv`` (the
    subcommand first) fail to import, as if it were not installed (unless it is imported
    already)."""
    for name in not_imported(argv):
        sys.modules.setdefault(name, None)  # type: ignore[arg-type]


@contextlib.contextmanager
def blocked_modules(names: Sequence[str]) -> Iterator[None]:
    """``names`` fail to import within the ``with`` only (those not imported already), as
    if not installed; importable again afterwards."""
    added = [name for name in names if name not in sys.modules]
    for name in added:
        sys.modules[name] = None  # type: ignore[assignment]
    try:
        yield
    finally:
        for name in added:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]


def blocked(argv: Sequence[str]) -> contextlib.AbstractContextManager[None]:
    """:func:`blocked_modules` of what :func:`not_imported` names for ``argv`` (the runner,
    while it imports the ECU's modules before forking it: numba's import would import
    scipy, for nothing)."""
    return blocked_modules(not_imported(argv))
