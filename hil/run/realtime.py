"""Whether a realtime run held its rate: a run that did not is marked invalid, not reported
as if it had.

A realtime run paces the plant to the wall clock, simulated time running at ``time_scale``
times wall time (``--time-scale``; 1: 10 kHz). Where that cannot be held (the emulated VM
runs far below 10 kHz) the run still produces numbers, but they describe a loop that never
ran at its rate: no control may have happened at all. :func:`judge_realtime` compares the
achieved rate and the deadline record with :class:`RealtimeLimits`; ``porpoise plant`` and
``porpoise hil`` print the verdict and exit 1 for an invalid run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class RealtimeLimits:
    """What a valid realtime run must achieve."""

    min_rate_share: float = 0.95  # achieved cycles/s over the paced rate
    max_miss_share: float = 0.01  # cycles that started a whole period late
    max_missing_share: float = 0.01  # cycles whose command never came


@dataclass(frozen=True)
class RealtimeVerdict:
    """A realtime run against :class:`RealtimeLimits`."""

    time_scale: float
    target_cycles_per_s: float
    achieved_cycles_per_s: float
    deadline_misses: int
    missing_commands: int
    cycles: int
    limits: RealtimeLimits

    @property
    def problems(self) -> list[str]:
        """Each limit not held, in words."""
        lim, out = self.limits, []
        if self.achieved_cycles_per_s < lim.min_rate_share * self.target_cycles_per_s:
            out.append(f"achieved {self.achieved_cycles_per_s:.0f} cycles/s, expected at least "
                       f"{lim.min_rate_share:.0%} of {self.target_cycles_per_s:.0f}")
        if self.deadline_misses > lim.max_miss_share * self.cycles:
            out.append(f"{self.deadline_misses} of {self.cycles} deadlines missed, expected "
                       f"at most {lim.max_miss_share:.0%}")
        if self.missing_commands > lim.max_missing_share * self.cycles:
            out.append(f"{self.missing_commands} of {self.cycles} commands missing, expected "
                       f"at most {lim.max_missing_share:.0%}")
        return out

    @property
    def valid(self) -> bool:
        """Every limit held."""
        return not self.problems

    def reason(self) -> str | None:
        """One line on why the run is invalid, or ``None``."""
        if self.valid:
            return None
        return (f"realtime run at time scale {self.time_scale:g} is invalid: "
                + "; ".join(self.problems) + " (try a smaller --time-scale)")

    def as_dict(self) -> dict[str, Any]:
        """The ``summary.json`` fields."""
        return {"time_scale": self.time_scale, "target_cycles_per_s": self.target_cycles_per_s,
                "realtime_valid": self.valid, "realtime_invalid_reason": self.reason(),
                "realtime_limits": self.limits.__dict__}


def judge_realtime(*, cycles: int, wall_s: float, deadline_misses: int,
                   missing_commands: int, dt_s: float, time_scale: float,
                   limits: RealtimeLimits | None = None) -> RealtimeVerdict:
    """The verdict on a realtime run of ``cycles`` in ``wall_s`` seconds."""
    return RealtimeVerdict(time_scale=time_scale, target_cycles_per_s=time_scale / dt_s,
                           achieved_cycles_per_s=cycles / wall_s if wall_s > 0 else 0.0,
                           deadline_misses=deadline_misses, missing_commands=missing_commands,
                           cycles=cycles, limits=limits or RealtimeLimits())


def judge_report(report: Any, *, time_scale: float,
                 limits: RealtimeLimits | None = None) -> RealtimeVerdict:
    """:func:`judge_realtime` on a realtime :class:`~hil.nodes.plant.PlantRunReport`."""
    return judge_realtime(cycles=int(report.commands.size), wall_s=report.wall_s,
                          deadline_misses=report.deadline_misses,
                          missing_commands=int(report.actuator["missing_commands"] or 0),
                          dt_s=report.result.config.dt_s, time_scale=time_scale,
                          limits=limits)
