"""A run's plant inputs, computed on the host and handed to the plant in the VM as a file.

The plant's airspeed and road traces and its starting equilibrium
(:func:`hil.loop.simulation.plant_start`) need scipy (the equilibrium's root finder, a
telemetry lap's resampling): about 15 s of imports inside the emulated VM, on the plant's
critical path to its first cycle. ``porpoise hil`` computes them on the host before the VM
boots (:func:`write_plant_start`), in its output folder, and the guest's plant reads them
(``porpoise plant --plant-inputs FILE``, :func:`read_plant_start`) instead of importing
scipy.optimize to solve its equilibrium.

The file is an ``.npz`` of the arrays and a key: the SHA-256 of the run's
:class:`~hil.loop.simulation.SimConfig` as ``repr`` prints it (every field, floats exactly).
A plant whose own configuration gives another key refuses the file: the inputs were made
for another run. The in-process co-simulation that checks the run on the host computes the
same inputs itself, from the same configuration.
"""

from __future__ import annotations

import hashlib
import zipfile
from pathlib import Path

import numpy as np

from hil.errors import HilError
from hil.loop.simulation import PlantStart, SimConfig

ARRAYS = ("v_half", "r_half", "x0", "v_used_mps")
"""The file's arrays (the fields of :class:`~hil.loop.simulation.PlantStart`), beside ``key``."""


class PlantInputsError(HilError):
    """A plant-inputs file cannot be read, or was made for another run."""


def inputs_key(config: SimConfig) -> str:
    """The key of the run ``config``: SHA-256 of its ``repr``, hexadecimal."""
    return hashlib.sha256(repr(config).encode()).hexdigest()


def inputs_path(folder: Path, config: SimConfig) -> Path:
    """Where :func:`write_plant_start` puts the inputs of ``config`` in ``folder``."""
    return folder / f".plant-inputs-{inputs_key(config)[:16]}.npz"


def write_plant_start(path: Path, start: PlantStart, config: SimConfig) -> Path:
    """Write ``start`` (the inputs of ``config``) to ``path``; ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        np.savez(f, key=np.array(inputs_key(config)), v_half=start.v_half, r_half=start.r_half,
                 x0=start.x0, v_used_mps=np.array(start.v_used_mps))
    return path


def read_plant_start(path: Path, config: SimConfig) -> PlantStart:
    """The inputs in ``path``, checked to be those of ``config``.

    Raises
    ------
    PlantInputsError
        The file is missing or not what :func:`write_plant_start` writes, or its key is
        another run's.
    """
    try:
        with np.load(path, allow_pickle=False) as f:
            got = {name: f[name] for name in ("key", *ARRAYS)}
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise PlantInputsError(f"{path}: expected the plant inputs `porpoise hil` writes "
                               f"(arrays key, {', '.join(ARRAYS)}), got {exc}") from exc
    want = inputs_key(config)
    if str(got["key"]) != want:
        raise PlantInputsError(f"{path}: expected the plant inputs of this run (key "
                               f"{want[:16]}), got those of another run (key "
                               f"{str(got['key'])[:16]})")
    return PlantStart(v_half=got["v_half"], r_half=got["r_half"], x0=got["x0"],
                      v_used_mps=float(got["v_used_mps"]))
