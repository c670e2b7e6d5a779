"""A speed-scheduled controller: the study's design at each speed of a grid, interpolated.

The study's further work (section 4.2) proposes gain scheduling: softer at low speed, where
the fixed design shakes the car at start-up, stronger at high speed, against porpoising.
:func:`design_schedule` runs the whole design (:func:`firmware_model.design.design`) at each
speed of a grid, each linearised at its own equilibrium with the same reference height, and
realises each at 10 kHz (:func:`firmware_model.discretise.realise`). Between grid points the
realisation's tables are interpolated linearly in speed (:func:`interpolate`), and held at
the ends outside the grid: continuous in speed, so the command has no step where the speed
crosses a grid point, and the observer state and the integrator carry over unchanged.

:func:`frozen_speed_sweep` is the first of the checks the scheduled firmware needs: at every
grid point and on a dense sweep between them, the loop of the plant linearised at that speed
and the controller interpolated there, with the one-sample delay, is stable (spectral radius
below 1); and, for a speed that varies, a bound on the joint spectral radius of those loops
(their largest norm in one eigenvector basis: below 1, the loop is stable under arbitrary
variation of the speed, assuming the plant is its linear design model). Both are of the
float realisation by default; :mod:`firmware_model.schedule_checks` runs them on the
quantised tables.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from firmware_model.design import ControllerDesign, DesignInputs, design
from firmware_model.discretise import (
    SAMPLE_TIME_S,
    WARMUP_S,
    ActuatorSpec,
    DiscreteController,
    Discretisation,
    realise,
)
from firmware_model.errors import DesignError
from plant_sim.sensors import SensorSuite

KMH = 3.6
"""km/h per m/s."""
MAX_SPEED_KMH = 400.0
"""Largest grid speed accepted [km/h] (the scenarios' limit)."""
INTERPOLATED = ("phi", "g_in", "bias", "k_s", "k_i", "u_star", "ts_ce")
"""The realisation's fields that change with speed (the rest are the same at every point)."""


@dataclass(frozen=True)
class Schedule:
    """The designs and realisations at each speed of the grid, in increasing speed."""

    speeds_mps: tuple[float, ...]
    designs: tuple[ControllerDesign, ...]
    controllers: tuple[DiscreteController, ...]
    sensors: SensorSuite
    inputs: DesignInputs
    """The plant and tunings of every point (each point's ``v_star_mps`` is its speed, its
    ``eps1_max_m`` scaled by its :attr:`eps1_scales`)."""
    eps1_scales: tuple[float, ...] = ()
    """Each point's factor on the height tolerance ``eps1_max_m`` (empty: 1 everywhere): a
    tuning schedule, e.g. softer at low speed."""

    @property
    def speeds_kmh(self) -> tuple[float, ...]:
        """The grid in km/h."""
        return tuple(v * KMH for v in self.speeds_mps)


def parse_speeds(text: str) -> tuple[float, ...]:
    """The grid of ``--schedule KMH,KMH,...`` in km/h.

    Raises
    ------
    DesignError
        Fewer than two speeds, a speed that is not a number above 0 and at most 400 km/h,
        or speeds not strictly increasing.
    """
    parts = [p.strip() for p in text.split(",") if p.strip()]
    try:
        speeds = tuple(float(p) for p in parts)
    except ValueError:
        raise DesignError(f"--schedule expects speeds in km/h separated by commas (e.g. "
                          f"100,200,300), got {text!r}") from None
    check_grid(speeds)
    return speeds


def check_grid(speeds_kmh: Sequence[float]) -> None:
    """Refuse a grid of fewer than two speeds, out of (0, 400] km/h or not increasing."""
    if len(speeds_kmh) < 2:
        raise DesignError(f"a schedule needs at least two speeds, got {list(speeds_kmh)}")
    bad = [v for v in speeds_kmh if not (np.isfinite(v) and 0.0 < v <= MAX_SPEED_KMH)]
    if bad:
        raise DesignError(f"schedule speeds must lie above 0 and at most {MAX_SPEED_KMH:g} "
                          f"km/h (the linearisation needs a speed; below the grid the lowest "
                          f"point's design holds), got {bad}")
    if any(b <= a for a, b in itertools.pairwise(speeds_kmh)):
        raise DesignError(f"schedule speeds must increase strictly, got {list(speeds_kmh)}")


def design_schedule(speeds_kmh: Sequence[float], *, inputs: DesignInputs | None = None,
                    sensors: SensorSuite | None = None, actuator: ActuatorSpec | None = None,
                    ts: float = SAMPLE_TIME_S, method: Discretisation = Discretisation.ZOH,
                    delay: int = 1, ref_raise_m: float = 0.0,
                    warmup_s: float = WARMUP_S,
                    eps1_scales: Sequence[float] = ()) -> Schedule:
    """The study's design and its realisation at each speed of the grid.

    ``inputs`` gives the plant and tunings (its own ``v_star_mps`` is replaced by each grid
    speed); the reference height is the same at every speed (the study's ``z_max + h``,
    raised by ``ref_raise_m``). ``eps1_scales`` (one per grid speed, or empty) scales the
    height tolerance ``eps1_max_m`` point by point: a larger one is a softer controller.

    Raises
    ------
    DesignError
        A bad grid (:func:`check_grid`) or scales (:func:`check_scales`), or a speed where
        the design fails.
    """
    check_grid(speeds_kmh)
    scales = check_scales(eps1_scales, len(speeds_kmh))
    base = inputs or DesignInputs()
    sensors, actuator = sensors or SensorSuite(), actuator or ActuatorSpec()
    designs, controllers = [], []
    for v_kmh, scale in zip(speeds_kmh, scales, strict=True):
        lqi = replace(base.lqi, eps1_max_m=base.lqi.eps1_max_m * scale)
        try:
            d = design(replace(base, v_star_mps=v_kmh / KMH, lqi=lqi))
        except DesignError as exc:
            raise DesignError(f"the design at {v_kmh:g} km/h failed: {exc}") from exc
        designs.append(d)
        controllers.append(realise(d, sensors=sensors, actuator=actuator, ts=ts,
                                   method=method, delay=delay, ref_raise_m=ref_raise_m,
                                   warmup_s=warmup_s))
    return Schedule(speeds_mps=tuple(v / KMH for v in speeds_kmh), designs=tuple(designs),
                    controllers=tuple(controllers), sensors=sensors, inputs=base,
                    eps1_scales=tuple(eps1_scales))


def check_scales(scales: Sequence[float], points: int) -> tuple[float, ...]:
    """The per-point ``eps1_max`` factors, one per grid point (1 everywhere when empty).

    Raises
    ------
    DesignError
        Not one per grid point, or a factor that is not a finite number above 0.
    """
    if not scales:
        return (1.0,) * points
    if len(scales) != points:
        raise DesignError(f"expected one eps1 scale per grid speed ({points}), got "
                          f"{len(scales)}: {list(scales)}")
    bad = [s for s in scales if not (np.isfinite(s) and s > 0.0)]
    if bad:
        raise DesignError(f"eps1 scales must be finite numbers above 0, got {bad}")
    return tuple(float(s) for s in scales)


def parse_scales(text: str) -> tuple[float, ...]:
    """The factors of ``--schedule-eps1-scale F,F,...``.

    Raises
    ------
    DesignError
        A part that is not a number (the count is checked against the grid later).
    """
    try:
        return tuple(float(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise DesignError(f"--schedule-eps1-scale expects factors separated by commas (e.g. "
                          f"4,1,1,1), got {text!r}") from None


def bracket(speeds_mps: Sequence[float], v_mps: float) -> tuple[int, float]:
    """The grid interval of ``v_mps`` and the weight of its upper end: ``(i, w)`` with the
    value ``(1 - w) * at[i] + w * at[i + 1]``; held at the ends outside the grid."""
    s = np.asarray(speeds_mps)
    if v_mps <= s[0]:
        return 0, 0.0
    if v_mps >= s[-1]:
        return len(s) - 2, 1.0
    i = int(np.searchsorted(s, v_mps, side="right")) - 1
    return i, float((v_mps - s[i]) / (s[i + 1] - s[i]))


def interpolate(schedule: Schedule, v_mps: float) -> DiscreteController:
    """The realisation at ``v_mps``: each speed-dependent table linear between its two grid
    neighbours (the other fields are the grid's, equal at every point)."""
    i, w = bracket(schedule.speeds_mps, v_mps)
    lo, hi = schedule.controllers[i], schedule.controllers[i + 1]
    mixed: dict[str, Any] = {}
    for name in INTERPOLATED:
        a, b = getattr(lo, name), getattr(hi, name)
        value = (1.0 - w) * np.asarray(a) + w * np.asarray(b)
        mixed[name] = float(value) if np.ndim(a) == 0 else np.ascontiguousarray(value)
    return lo._replace(**mixed)


@dataclass(frozen=True)
class SweepResult:
    """:func:`frozen_speed_sweep`'s answer.

    ``norms`` bound the loop under a *varying* speed: each is the induced 2-norm of a
    speed's loop matrix in the eigenvector basis ``V`` of the loop at ``basis_kmh``
    (``||V^-1 M V||``). For any induced norm the joint spectral radius of a set of matrices
    is at most their largest norm, so if every loop the speed can select has a norm below 1,
    the loop is stable however fast and however often the speed changes. The bound is taken
    over the swept speeds (between them the tables change smoothly), in floating point with
    ``V``'s condition number ``basis_condition``: a numerical statement, not an interval proof.
    """

    speeds_kmh: tuple[float, ...]
    spectral_radii: tuple[float, ...]
    norms: tuple[float, ...]
    basis_kmh: float
    basis_condition: float

    @property
    def switching_bound(self) -> float:
        """The largest norm: a bound on the joint spectral radius of the swept loops."""
        return max(self.norms)

    @property
    def worst(self) -> tuple[float, float]:
        """The largest spectral radius and the speed [km/h] where it is."""
        k = int(np.argmax(self.spectral_radii))
        return self.spectral_radii[k], self.speeds_kmh[k]

    @property
    def stable(self) -> bool:
        """Every frozen-speed loop of the sweep is stable."""
        return self.worst[0] < 1.0

    @property
    def stable_while_varying(self) -> bool:
        """The switching bound is below 1: stable under any variation of the speed."""
        return self.switching_bound < 1.0


def loop_matrices(schedule: Schedule, speeds_mps: Sequence[float] | np.ndarray, *,
                  controller_at: Callable[[float], DiscreteController] | None = None,
                  ) -> list[np.ndarray]:
    """The closed loop's matrix at each speed: the plant linearised there (its own
    equilibrium), the controller there (``controller_at(v_mps)``; by default the float
    realisation interpolated, :func:`interpolate`), the realisation's one-sample delay."""
    from firmware_model.loop_analysis import discrete_closed_loop, tilde_realisation

    base = schedule.inputs
    acc, pot = schedule.sensors.accelerometer, schedule.sensors.potentiometer
    loops = []
    for v in speeds_mps:
        plant = design(replace(base, v_star_mps=float(v)))
        dc = controller_at(float(v)) if controller_at else interpolate(schedule, float(v))
        r = tilde_realisation(dc, acc_lsb_mps2=acc.lsb_g * base.params.car.g,
                              pot_lsb_m=pot.lsb_m)
        loops.append(discrete_closed_loop(plant, r, ts=dc.ts, delay=dc.delay))
    return loops


def frozen_speed_sweep(schedule: Schedule, *, points_per_interval: int = 10,
                       controller_at: Callable[[float], DiscreteController] | None = None,
                       ) -> SweepResult:
    """The spectral radius of the loop at each grid speed and ``points_per_interval - 1``
    speeds inside each interval: the plant linearised at that speed (its own equilibrium),
    the controller there (``controller_at(v_mps)``; by default the float realisation
    interpolated, :func:`interpolate`), the realisation's one-sample delay; and each loop's
    norm in one basis, for the bound under a varying speed (:class:`SweepResult`)."""
    from firmware_model.loop_analysis import spectral_radius

    grid = np.asarray(schedule.speeds_mps)
    speeds = np.unique(np.concatenate([
        np.linspace(a, b, points_per_interval + 1) for a, b in itertools.pairwise(grid)
    ]))
    loops = loop_matrices(schedule, speeds, controller_at=controller_at)
    k_basis = len(speeds) // 2
    _, basis = np.linalg.eig(loops[k_basis])
    inverse = np.linalg.inv(basis)
    return SweepResult(speeds_kmh=tuple(float(v) * KMH for v in speeds),
                       spectral_radii=tuple(spectral_radius(m) for m in loops),
                       norms=tuple(float(np.linalg.norm(inverse @ m @ basis, 2)) for m in loops),
                       basis_kmh=float(speeds[k_basis]) * KMH,
                       basis_condition=float(np.linalg.cond(basis)))
