"""The verdict on a laser fault: its reaction against the laser path's trust rule.

Each reaction of :class:`~hil.faults.spec.Reaction` for the laser is checked on the laser
trace (:class:`~hil.faults.laser.LaserTrace`: the laser path per cycle, the LaserHeight
frames on the wire, the EcuLaser reports) and the plant's truth:

* ``LASER-DEGRADED``: degraded exactly at :func:`~hil.faults.laser.expected_degradation`
  (``timeout + 1`` samples after the last valid reading; ``timeout`` cycles after the
  fault's start at the latest), held degraded to the fault's end, the floor never lower
  than before the fault (the degraded reference is raised), trusted again exactly at the
  ``recover``-th valid reading taken after the fault, one degradation counted in EcuLaser,
  the invalid readings counted (a dropout) or the out-of-sequence ones (a frame timeout);
* ``LASER-REFUSED``: never degraded; for an offset jump every reading of the window
  refused (EcuLaser_Refused moves by the readings in the window), the first at the
  window's first reading; for a noise burst refusals only between the window's first
  delivery and its last;
* ``LASER-TRUSTED``: never degraded and nothing refused (the finding that nothing catches
  a stuck laser or an offset below the disagree bound).

Every EcuLaser report must carry the laser path's Degraded flag and refusal count of its
cycle. The ECU's own state machine must stay in RUN: a laser fault is not a sensor fault.
"""

from __future__ import annotations

import numpy as np

from hil.faults.laser import (
    RESYNC_FRAMES,
    LaserTrace,
    expected_degradation,
    expected_recovery,
    first_change,
    reports_match,
    window_readings,
)
from hil.faults.spec import LASER_LATENCY, FaultKind, FaultSpec, Reaction


def laser_reaction(spec: FaultSpec, trace: LaserTrace, floor_m: np.ndarray
                   ) -> tuple[int | None, str, list[str]]:
    """Cycles from the fault's start to its reaction, the reaction reached (the laser's
    state as a name) and the problems found."""
    reaction = spec.expectation.reaction
    problems = reports_match(trace)
    if reaction is Reaction.LASER_DEGRADED:
        detect, more = _degraded(spec, trace, floor_m)
    elif reaction is Reaction.LASER_REFUSED:
        detect, more = _refused(spec, trace)
    else:
        detect, more = None, _trusted(spec, trace)
    problems += more
    reached = "LASER-DEGRADED" if trace.degraded[spec.start:].any() else (
        "LASER-REFUSED" if trace.refused[-1] > trace.refused[spec.start - 1] else
        "LASER-TRUSTED")
    return detect, reached, problems


def _degraded(spec: FaultSpec, trace: LaserTrace, floor_m: np.ndarray
              ) -> tuple[int | None, list[str]]:
    out = []
    want = expected_degradation(trace, spec)
    got = first_change(trace.degraded, spec.start)
    if want is None or got != want:
        out.append(f"the trust rule degrades the laser at cycle {want}, got {got}")
    if got is not None and not trace.degraded[got:spec.end].all():
        out.append(f"the laser trusted again inside the fault's window (cycles {got}.."
                   f"{spec.end})")
    rejected = trace.report_counter("EcuLaser_RejWrongSeq", spec.start)
    back = expected_recovery(trace, spec, rejected=rejected)
    again = first_change(trace.degraded, spec.end) if got is not None else None
    if back is None or again != back:
        out.append(f"the trust rule trusts the laser again at cycle {back} ({rejected} "
                   f"readings out of sequence, then the recover run of valid ones), got "
                   f"{again}")
    before = floor_m[max(spec.start - spec.duration, 0):spec.start]
    if got is not None and floor_m[got:spec.end].min() < before.min():
        out.append(f"degraded, the floor fell to {floor_m[got:spec.end].min() * 1e3:.2f} mm, "
                   f"below its {before.min() * 1e3:.2f} mm before the fault: the degraded "
                   "reference is raised")
    out += _counted(spec, trace, rejected)
    return (None if got is None else got - spec.start), out


def _counted(spec: FaultSpec, trace: LaserTrace, rejected: int) -> list[str]:
    """EcuLaser's counters over the fault: one degradation, the invalid or the out-of-
    sequence readings, nothing refused."""
    moved = {name: trace.report_counter(f"EcuLaser_{name}", spec.start)
             for name in ("Degradations", "Invalid", "Refused")}
    invalid = window_readings(trace, spec) if spec.kind is FaultKind.LASER_DROPOUT else 0
    want = {"Degradations": 1, "Invalid": invalid, "Refused": 0}
    out = [f"EcuLaser_{k} moved by {moved[k]}, expected {v}" for k, v in want.items()
           if moved[k] != v]
    timeout = spec.kind is FaultKind.LASER_FRAME_TIMEOUT
    if (timeout and not 0 < rejected <= RESYNC_FRAMES) or (not timeout and rejected):
        out.append(f"EcuLaser_RejWrongSeq moved by {rejected}, expected "
                   f"{f'1..{RESYNC_FRAMES} (the counter jump)' if timeout else 0}")
    return out


def _refused(spec: FaultSpec, trace: LaserTrace) -> tuple[int | None, list[str]]:
    out = _never_degraded(spec, trace)
    first = first_change(trace.refused, spec.start)
    readings = [k for k, _, _ in trace.readings]
    if spec.kind is FaultKind.LASER_OFFSET_JUMP:
        inside = [k for k in readings if spec.start <= k < spec.end]
        moved = int(trace.refused[spec.end - 1] - trace.refused[spec.start - 1])
        if moved != len(inside) or not inside or first != inside[0]:
            out.append(f"every reading of the window refused: {len(inside)} from cycle "
                       f"{inside[0] if inside else None}, got {moved} from cycle {first}")
        lo, hi = spec.start, spec.end
    else:  # the texture of measurements in the window, delivered LASER_LATENCY later
        lo, hi = spec.start + LASER_LATENCY, spec.end + LASER_LATENCY
    outside = int(trace.refused[lo - 1] - trace.refused[spec.start - 1]
                  + trace.refused[-1] - trace.refused[hi - 1])
    if outside:
        out.append(f"{outside} reading(s) refused outside the faulty deliveries "
                   f"(cycles {lo}..{hi})")
    return (None if first is None else first - spec.start), out


def _never_degraded(spec: FaultSpec, trace: LaserTrace) -> list[str]:
    hits = np.flatnonzero(trace.degraded[spec.start:])
    return [] if not hits.size else [f"the laser degraded at cycle {spec.start + int(hits[0])}"
                                     f": {spec.kind.value} never silences it"]


def _trusted(spec: FaultSpec, trace: LaserTrace) -> list[str]:
    out = _never_degraded(spec, trace)
    moved = int(trace.refused[-1] - trace.refused[spec.start - 1])
    if moved:
        out.append(f"{moved} reading(s) refused: {spec.kind.value} at {spec.name} is not "
                   "expected to disagree by the bound")
    return out


def floor_shift_mm(spec: FaultSpec, floor_m: np.ndarray) -> float:
    """The floor's mean over the window's last tenth less its mean over as long before the
    fault [mm] (what the fault did to the ride height, reported)."""
    tenth = max(spec.duration // 10, 1)
    late = floor_m[spec.end - tenth:spec.end]
    early = floor_m[spec.start - tenth:spec.start]
    return float((late.mean() - early.mean()) * 1e3)
