"""How long a machine keeps a busy process off its CPU (part of ``porpoise bench``).

A compiled loop does nothing but read ``CLOCK_MONOTONIC`` for :data:`PROBE_S` seconds and
counts the gaps between two reads longer than each of :data:`GAPS_MS`: time in which the
process did not run (the kernel's interrupts and other tasks, and on a virtual machine its
vCPU not scheduled by the host). A realtime run's plant spins the same way between its
cycles, so a gap longer than its period is a deadline it misses whatever the code does:
run beside the realtime sweeps (in the VM's boot and on the host), the counts show whether
the machine or the code limits a time scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.frames.wire_clock import monotonic_ns
from plant_sim.jit import jit

PROBE_S = 2.0
GAPS_MS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0)
"""The gap lengths counted: the periods of the realtime sweep's time scales (x1 to x0.01)."""


@jit
def _spin(duration_ns: int, limits_ns: np.ndarray, counts: np.ndarray) -> int:
    """Spin for ``duration_ns``; ``counts[i]``: gaps longer than ``limits_ns[i]``; returns
    the longest gap [ns]."""
    start = monotonic_ns()
    last, longest = start, 0
    while last - start < duration_ns:
        now = monotonic_ns()
        gap = now - last
        last = now
        if gap > longest:
            longest = gap
        for i in range(limits_ns.size):
            if gap > limits_ns[i]:
                counts[i] += 1
    return longest


def stall_probe(*, seconds: float = PROBE_S) -> dict[str, Any]:
    """The probe of the module docstring: gaps longer than each of :data:`GAPS_MS` per
    second, and the longest [ms]."""
    limits = np.array([round(g * 1e6) for g in GAPS_MS], dtype=np.int64)
    _spin(1_000_000, limits, np.zeros_like(limits))  # compiled (or loaded) before it counts
    counts = np.zeros_like(limits)
    longest = _spin(round(seconds * 1e9), limits, counts)
    return {"seconds": seconds, "longest_ms": longest / 1e6,
            "per_s": {f"{g:g}": float(c) / seconds for g, c in zip(GAPS_MS, counts,
                                                                    strict=True)}}


@dataclass(frozen=True)
class StallBound:
    """What a probe's stalls allow a realtime run of ``period_ms`` periods lasting ``run_s``.

    A stall shorter than the period costs no deadline (``free``). One longer than two
    periods always costs one at least: the cycle the loop waited for was due within a period
    of the stall's start, and it is reached more than a period after it was due. So the
    stalls longer than two periods per second, times the run's length, are deadlines
    the run must be expected to miss whatever its code (``misses_at_least``).
    """

    period_ms: float
    free: bool
    misses_at_least: float

    @property
    def excluded(self) -> bool:
        """A run without a deadline miss is not to be expected on this machine."""
        return self.misses_at_least >= 1.0


def stall_bound(probe: dict[str, Any], *, period_ms: float, run_s: float) -> StallBound:
    """The :class:`StallBound` of ``probe`` (:func:`stall_probe`'s result) for a run of
    ``run_s`` seconds at ``period_ms``; the stalls counted from the probe's shortest gap of
    at least two periods (none such: 0, unless its longest stall is that long)."""
    free = probe["longest_ms"] < period_ms
    over = [g for g in probe["per_s"] if float(g) >= 2 * period_ms]
    if over:
        per_s = probe["per_s"][over[0]]
    else:  # beyond the gaps counted: the longest alone, if it is that long
        per_s = 1.0 / probe["seconds"] if probe["longest_ms"] >= 2 * period_ms else 0.0
    return StallBound(period_ms=period_ms, free=free, misses_at_least=per_s * run_s)


def stall_row(where: str, probe: dict[str, Any] | None) -> str:
    """The BENCHMARKS.md row of one probe (``where``: the machine it ran on)."""
    if not probe:
        return f"| stalls ({where}) | not measured | - | - |"
    per_s = ", ".join(f"> {g} ms {n:.1f}/s" for g, n in probe["per_s"].items())
    return (f"| stalls ({where}) | longest {probe['longest_ms']:.2f} ms | - | a compiled loop "
            f"reading CLOCK_MONOTONIC for {probe['seconds']:g} s, gaps between two reads: "
            f"{per_s}; a gap longer than a realtime period is a deadline missed whatever the "
            f"code ({__name__}) |")
