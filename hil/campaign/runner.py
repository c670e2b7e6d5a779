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
import os
import signal
import threading
import time
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.campaign.executors import ExecutorSpec, execute, open_executor
from hil.campaign.spec import (
    DEFAULT_LASER_VARY,
    DEFAULT_VARY,
    LASER_ERRORS,
    SCHEMA,
    CampaignSpec,
    parse_laser_vary,
    parse_vary,
    spec_from_options,
)
from hil.campaign.store import (
    RESULTS_FILE,
    CampaignError,
    CampaignSpecError,
    ResultStore,
    record,
)
from hil.campaign.worker import SampleResult, SampleSpec, run_sample

__all__ = ["DEFAULT_LASER_VARY", "DEFAULT_VARY", "LASER_ERRORS", "SCHEMA", "CampaignError",
           "CampaignRun", "CampaignSpec", "CampaignSpecError", "parse_laser_vary",
           "parse_vary", "run_campaign", "sample_spec", "spec_from_options", "write_outputs"]

Worker = Callable[[SampleSpec], SampleResult]
Progress = Callable[[int, int, int], None]
"""``progress(done, total, failed)`` after every finished sample."""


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
        ref_raise_m=spec.ref_raise_m, laser_fail_at_s=spec.laser_fail_at_s,
    )


def validate(spec: CampaignSpec) -> None:
    """Fail early on what would fail every sample: scenarios, duration, hold and a
    laser failure after a trace."""
    from hil.campaign.cases import parse_case
    from hil.loop.simulation import SimConfig
    from plant_sim.scenarios import parse_scenario

    for name in spec.scenarios:
        scenario, environment = parse_case(name)
        config = SimConfig(profile=parse_scenario(scenario), duration_s=spec.duration_s,
                           hold_s=spec.hold_s, environment=environment)
        fail = spec.laser_fail_at_s
        if fail is not None and not fail < config.trace_duration_s:
            raise CampaignError(f"laser failure at {fail} s: expected a time within the "
                                f"{config.trace_duration_s:g} s trace of {name}")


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
