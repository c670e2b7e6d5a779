"""``python -m hil`` is the ``porpoise`` command."""

from __future__ import annotations

import sys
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

if len(sys.argv) > 1:
    for _name in NOT_IMPORTED.get(sys.argv[1], ()):
        sys.modules.setdefault(_name, None)  # type: ignore[arg-type]

from hil.cli import main  # noqa: E402  (after the entries above, on purpose)

sys.exit(main())
