"""``porpoise campaign``: Monte Carlo robustness of the nominal firmware on perturbed plants.

A campaign is a :class:`CampaignSpec` (which parameters vary by how many percent, the
scenarios, noise, seed) and a number of samples. Sample ``i`` depends only on the spec and
``i`` (:func:`sample_spec`): each parameter's factor is uniform in ``1 +/- percent/100``,
drawn from a generator seeded by ``(seed, i, parameter name)``; the scenario is the
``i mod n``-th of the list; the noise seed is drawn from ``(seed, i)``. A campaign can
therefore be extended (more samples) and resumed, and a parameter's draws do not change
when another parameter is added.

Files in the output folder (:class:`ResultStore`): ``campaign.json`` (the spec),
``results.jsonl`` (one line per finished sample, appended and flushed as it arrives, so
Ctrl-C loses nothing), then ``results.csv``, ``summary.json`` and the plots. Rerunning the
same spec skips the samples already done; another spec in the same folder is an error
unless ``force``.

The driver (:func:`run_campaign`) runs the samples on a local process pool by default, on
a Dask or Ray cluster given an :class:`~hil.campaign.executors.ExecutorSpec`
(``--executor dask:ADDRESS``), or on any :class:`concurrent.futures.Executor` of the
caller's (:mod:`hil.campaign.executors`, ``docs/campaign.md``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import math
import os
import signal
import threading
import time
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firmware_model.tuning import IntegralSource, SensorSet
from hil.campaign.executors import ExecutorSpec, execute, open_executor
from hil.campaign.store import (
    RESULTS_FILE,
    CampaignError,
    CampaignSpecError,
    ResultStore,
    record,
)
from hil.campaign.worker import (
    SampleResult,
    SampleSpec,
    calibration_hash,
    canonical_name,
    run_sample,
)
from hil.run.defaults import DEFAULT_HOLD_S, DEFAULT_SCENARIO

__all__ = ["CampaignError", "CampaignRun", "CampaignSpec", "CampaignSpecError",
           "run_campaign", "sample_spec", "write_outputs"]

SCHEMA = "porpoise-campaign/1"
DEFAULT_VARY = {"m_s": 5.0, "unsprung_mass_kg": 10.0, "k_s": 10.0, "c_s": 20.0, "k_t": 10.0,
                "cl_max": 5.0, "cl_stall": 10.0, "sw_clw_m2": 10.0}
"""Percent of each parameter by default: masses, suspension, tyre, floor and wing."""
LASER_ERRORS = ("offset_m", "scale_error", "noise_factor")
"""The laser's own errors a campaign with the laser can vary, each uniform within
``+/-`` its half-width: the mounting offset [m] and the gain error (added to the
nominal 0), the factor on the sensor's noise and texture (around 1)."""
DEFAULT_LASER_VARY = {"offset_m": 1e-3, "scale_error": 0.01, "noise_factor": 0.5}
"""The laser's errors by default: +/-1 mm offset, +/-1 % gain, noise and texture x0.5-1.5."""

Worker = Callable[[SampleSpec], SampleResult]
Progress = Callable[[int, int, int], None]
"""``progress(done, total, failed)`` after every finished sample."""


@dataclass(frozen=True)
class CampaignSpec:
    """What identifies a campaign (the number of samples does not: it can grow).

    Parameters
    ----------
    vary : dict of str to float
        Canonical parameter name to its +/- percentage.
    scenarios : tuple of str
        Scenario names, used in turn.
    seed : int
        Campaign seed.
    duration_s : float or None
        Trace length after the hold; ``None`` takes each scenario's own.
    hold_s : float
        Hold at the starting speed [s].
    noise_scale : float
        Sensor noise multiplier.
    calibration_hash : str
        The firmware calibration every sample runs (the shipped one).
    sensors : str
        A :class:`~firmware_model.tuning.SensorSet` value: ``acc,pot`` runs the shipped
        firmware, ``acc,pot,laser`` the laser design's firmware (its fixed-point model, on
        the calibration built from the laser design; the C port is to come).
    laser_vary : dict of str to float
        With the laser: each of :data:`LASER_ERRORS` to its half-width.
    laser_integral : str
        With the laser: what its integral action drives, an
        :class:`~firmware_model.tuning.IntegralSource` value.
    """

    vary: dict[str, float]
    scenarios: tuple[str, ...] = (DEFAULT_SCENARIO,)
    seed: int = 0
    duration_s: float | None = None
    hold_s: float = DEFAULT_HOLD_S
    noise_scale: float = 1.0
    calibration_hash: str = field(default_factory=calibration_hash)
    sensors: str = SensorSet.ACC_POT.value
    laser_vary: dict[str, float] = field(default_factory=dict)
    laser_integral: str = IntegralSource.LASER.value

    def __post_init__(self) -> None:
        if self.laser_integral not in [i.value for i in IntegralSource]:
            raise CampaignError(f"laser integral must be one of "
                                f"{[i.value for i in IntegralSource]}, got {self.laser_integral!r}")
        try:
            laser = SensorSet(self.sensors) is SensorSet.ACC_POT_LASER
        except ValueError:
            raise CampaignError(f"sensors must be one of {[s.value for s in SensorSet]}, "
                                f"got {self.sensors!r}") from None
        if self.laser_vary and not laser:
            raise CampaignError(f"laser errors need the laser among the sensors, got "
                                f"sensors {self.sensors!r}")
        for name, width in self.laser_vary.items():
            if name not in LASER_ERRORS:
                raise CampaignError(f"unknown laser error {name!r}; expected one of "
                                    f"{list(LASER_ERRORS)}")
            if not (math.isfinite(width) and 0.0 <= width < (1.0 if name != "offset_m"
                                                                else 0.01)):
                raise CampaignError(f"laser error {name}: half-width must be within 0 <= w < "
                                    f"{'0.01 m' if name == 'offset_m' else '1'}, got {width!r}")
        for name, pct in self.vary.items():
            if canonical_name(name) != name:
                raise CampaignError(f"parameter {name!r} must be given canonically as "
                                    f"{canonical_name(name)!r}")
            if not (math.isfinite(pct) and 0.0 <= pct < 100.0):
                raise CampaignError(f"{name}: percentage must be within 0 <= p < 100, "
                                    f"got {pct!r}")
        if not self.scenarios:
            raise CampaignError("at least one scenario is needed, got none")
        if self.seed < 0:
            raise CampaignError(f"seed must be >= 0, got {self.seed!r}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise CampaignError(f"duration must be > 0 s, got {self.duration_s!r}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise CampaignError(f"hold must be >= 0 s, got {self.hold_s!r}")
        if not (math.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise CampaignError(f"noise scale must be >= 0, got {self.noise_scale!r}")

    def as_dict(self) -> dict[str, Any]:
        """The spec as written to ``campaign.json`` (with its schema)."""
        d = asdict(self)
        d["scenarios"] = list(self.scenarios)
        if self.sensors == SensorSet.ACC_POT.value:  # as written before the laser: old
            del d["sensors"], d["laser_vary"], d["laser_integral"]  # old campaign folders
            # resume unchanged
        return {"schema": SCHEMA, **d}


def parse_vary(items: Iterable[str]) -> dict[str, float]:
    """Parse ``["k_s=10,k_t=10", "m_s=5"]`` into canonical name -> percent.

    Raises
    ------
    CampaignError
        On a malformed item, an unknown name, or a name given twice.
    """
    out: dict[str, float] = {}
    for item in items:
        for part in filter(None, (p.strip() for p in item.split(","))):
            name, sep, value = part.partition("=")
            try:
                pct = float(value)
            except ValueError:
                pct = math.nan
            if not sep or not math.isfinite(pct):
                raise CampaignError(f"--vary expects NAME=PERCENT, e.g. k_s=10, got {part!r}")
            canon = canonical_name(name.strip())
            if canon in out:
                raise CampaignError(f"--vary gives {canon!r} twice")
            out[canon] = pct
    return out


def _uniform(seed: int, index: int, key: str) -> float:
    """A uniform draw in [0, 1) that depends only on ``(seed, index, key)``."""
    ss = np.random.SeedSequence([seed, index, zlib.crc32(key.encode())])
    return float(np.random.default_rng(ss).random())


def sample_factors(seed: int, index: int, vary: Mapping[str, float]) -> dict[str, float]:
    """Factors of sample ``index``: each uniform in ``1 +/- percent/100``."""
    return {name: 1.0 + pct / 100.0 * (2.0 * _uniform(seed, index, name) - 1.0)
            for name, pct in vary.items()}


def sample_spec(spec: CampaignSpec, index: int) -> SampleSpec:
    """The :class:`SampleSpec` of sample ``index`` (a function of ``spec`` and ``index``)."""
    if index < 0:
        raise CampaignError(f"sample index must be >= 0, got {index}")
    factors = sample_factors(spec.seed, index, spec.vary)
    noise = int(_uniform(spec.seed, index, "noise seed") * 2**31)
    laser = {name: (1.0 if name == "noise_factor" else 0.0)
             + width * (2.0 * _uniform(spec.seed, index, f"laser {name}") - 1.0)
             for name, width in spec.laser_vary.items()}
    return SampleSpec(
        index=index, factors=tuple(factors.items()),
        scenario=spec.scenarios[index % len(spec.scenarios)], noise_seed=noise,
        duration_s=spec.duration_s, hold_s=spec.hold_s, noise_scale=spec.noise_scale,
        calibration_hash=spec.calibration_hash, sensors=spec.sensors,
        laser=tuple(laser.items()), laser_integral=spec.laser_integral,
    )


def validate(spec: CampaignSpec) -> None:
    """Fail early on what would fail every sample: scenarios, duration and hold."""
    from hil.loop.simulation import SimConfig
    from plant_sim.scenarios import parse_scenario

    for name in spec.scenarios:
        SimConfig(profile=parse_scenario(name), duration_s=spec.duration_s, hold_s=spec.hold_s)


@dataclass(frozen=True)
class CampaignRun:
    """What a call of :func:`run_campaign` did, and the records it covers."""

    spec: CampaignSpec
    out: Path
    samples: int
    records: list[dict[str, Any]]
    computed: int
    skipped: int
    wall_s: float


def run_campaign(spec: CampaignSpec, *, samples: int, out: Path,
                 executor: cf.Executor | ExecutorSpec | None = None,
                 workers: int | None = None,
                 force: bool = False, retry_failed: bool = False,
                 worker: Worker = run_sample, max_in_flight: int | None = None,
                 progress: Progress | None = None) -> CampaignRun:
    """Run (or resume, or extend) a campaign in ``out``.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    samples : int
        Samples ``0 .. samples-1`` are wanted; those already in ``out`` are skipped.
    out : pathlib.Path
        Output folder.
    executor : concurrent.futures.Executor or ExecutorSpec, optional
        Runs the samples: an executor of the caller's (who shuts it down), or a parsed
        ``--executor`` (:func:`~hil.campaign.executors.parse_executor`), started and stopped
        here. Default: a local process pool of ``workers`` processes (``os.cpu_count()``);
        ``workers=1`` runs in this process.
    workers : int, optional
        Local processes, or the workers of a ``dask:local`` / ``ray:local`` cluster.
    force : bool
        Discard results of another spec in ``out`` instead of refusing.
    retry_failed : bool
        Run again the samples recorded as failed.
    worker : callable
        The sample function (tests replace it).
    max_in_flight : int, optional
        Submitted but unfinished samples (default: four per worker core, or 256 on an
        executor of the caller's).
    progress : callable, optional
        ``progress(done, total, failed)`` after every sample.
    """
    if samples < 1:
        raise CampaignError(f"--samples must be >= 1, got {samples}")
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise CampaignError(f"--workers must be >= 1, got {workers}")
    validate(spec)
    store = ResultStore(out, spec.as_dict(), force=force)
    try:
        with _terminate_as_interrupt():
            return _run(store, spec, samples, executor=executor, workers=workers,
                        retry_failed=retry_failed, worker=worker,
                        max_in_flight=max_in_flight, progress=progress)
    finally:
        store.close()


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, ``timeout``) ends a campaign as Ctrl-C does: finished samples
    kept, the pool shut down (in the main thread only, where Python handles signals)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _todo(done: Mapping[int, dict[str, Any]], samples: int, retry_failed: bool) -> list[int]:
    return [i for i in range(samples)
            if i not in done or (retry_failed and done[i].get("error") is not None)]


def _run(store: ResultStore, spec: CampaignSpec, samples: int, *,
         executor: cf.Executor | ExecutorSpec | None, workers: int, retry_failed: bool,
         worker: Worker, max_in_flight: int | None, progress: Progress | None
         ) -> CampaignRun:
    t0 = time.perf_counter()
    done = store.load()
    todo = _todo(done, samples, retry_failed)
    failed = sum(1 for i in range(samples) if i in done and i not in todo
                 and done[i].get("error") is not None)
    finished = samples - len(todo)
    with (open_executor(executor, workers=workers, samples=len(todo)) as (pool, default),
          store.appender() as append):
        for s, result in execute((sample_spec(spec, i) for i in todo), executor=pool,
                                 worker=worker, max_in_flight=max_in_flight or default):
            rec = record(s, result)
            append(rec)
            done[s.index] = rec
            finished += 1
            failed += result.error is not None
            if progress:
                progress(finished, samples, failed)
    return CampaignRun(spec=spec, out=store.out, samples=samples,
                       records=[done[i] for i in range(samples)], computed=len(todo),
                       skipped=samples - len(todo), wall_s=time.perf_counter() - t0)


def spec_from_options(*, vary: Sequence[str] | None, scenarios: Sequence[str] | None,
                      seed: int, duration_s: float | None, hold_s: float,
                      noise_scale: float, sensors: str = SensorSet.ACC_POT.value,
                      laser_vary: Sequence[str] | None = None,
                      laser_integral: str = IntegralSource.LASER.value) -> CampaignSpec:
    """A :class:`CampaignSpec` from command-line style options (defaults where ``None``;
    with the laser, its errors default to :data:`DEFAULT_LASER_VARY`)."""
    laser = sensors == SensorSet.ACC_POT_LASER.value
    errors = (parse_laser_vary(laser_vary) if laser_vary
              else dict(DEFAULT_LASER_VARY) if laser else {})
    return CampaignSpec(vary=parse_vary(vary) if vary else dict(DEFAULT_VARY),
                        scenarios=tuple(scenarios or (DEFAULT_SCENARIO,)), seed=seed,
                        duration_s=duration_s, hold_s=hold_s, noise_scale=noise_scale,
                        sensors=sensors, laser_vary=errors, laser_integral=laser_integral)


def parse_laser_vary(items: Iterable[str]) -> dict[str, float]:
    """Parse ``["offset_m=0.001,scale_error=0.01"]`` into laser error -> half-width."""
    out: dict[str, float] = {}
    for item in items:
        for part in item.split(","):
            name, eq, value = part.strip().partition("=")
            try:
                out[name] = float(value)
            except ValueError:
                raise CampaignError(f"--vary-laser expects NAME=HALF_WIDTH, e.g. "
                                    f"offset_m=0.001, got {part!r}") from None
            if not eq:
                raise CampaignError(f"--vary-laser expects NAME=HALF_WIDTH, got {part!r}")
    return out


def write_outputs(run: CampaignRun, *, plots: bool = True) -> dict[str, Any]:
    """Write ``results.csv``, ``summary.json`` and (unless ``plots`` is false) the plots.

    Returns
    -------
    dict
        The summary, with the paths written under ``files``.
    """
    from hil.campaign.summary import summarise, write_csv

    summary = summarise(run.records, spec=run.spec.as_dict(), samples=run.samples,
                        computed=run.computed, wall_s=run.wall_s)
    files: dict[str, Any] = {"results": str(run.out / RESULTS_FILE),
             "table": str(write_csv(run.records, list(run.spec.vary), run.out / "results.csv")),
             "summary": str(run.out / "summary.json")}
    if plots:
        from hil.campaign.plots import write_plots

        files["plots"] = [str(p) for p in write_plots(run.records, run.spec.vary, run.out)]
    summary["files"] = files
    (run.out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return summary
