"""The folder of a campaign: its spec file, the appended results, and a lock.

``campaign.json`` holds the spec; ``results.jsonl`` one JSON line per finished sample,
appended and flushed as each arrives, so an interrupted campaign loses no finished sample.
Opening a folder with another spec is refused (:class:`CampaignSpecError`) unless forced;
a last line cut short by a hard kill is dropped; an exclusive lock keeps a second campaign
out of a folder in use.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from hil.campaign.errors import CampaignError, CampaignSpecError  # re-exported: their old home
from hil.campaign.worker import SampleResult, SampleSpec

SPEC_FILE, RESULTS_FILE, LOCK_FILE = "campaign.json", "results.jsonl", ".lock"
OUTPUT_FILES = ("results.csv", "summary.json", "stall_probability.png", "margin.png",
                "peak_accel.png")
"""Files derived from the results, removed with them by ``force``."""


def record(sample: SampleSpec, result: SampleResult) -> dict[str, Any]:
    """One line of ``results.jsonl``: the sample's inputs and its figures."""
    laser = {"laser": dict(sample.laser)} if sample.laser else {}
    return {"index": sample.index, "scenario": sample.scenario,
            "noise_seed": sample.noise_seed, "factors": dict(sample.factors), **laser,
            **{k: v for k, v in result.as_dict().items() if k != "index"}}


class ResultStore:
    """The campaign folder: spec file, appended results, and a lock against a second run."""

    def __init__(self, out: Path, spec: dict[str, Any], *, force: bool = False) -> None:
        self.out, self.spec = Path(out), spec
        self.out.mkdir(parents=True, exist_ok=True)
        self.results = self.out / RESULTS_FILE
        self._lock = self._acquire_lock()
        self._check_spec(force=force)
        self._repair_tail()

    def _acquire_lock(self) -> IO[str]:
        lock = (self.out / LOCK_FILE).open("w")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            lock.close()
            raise CampaignError(f"{self.out} is in use by another running campaign") from exc
        return lock

    def _check_spec(self, *, force: bool) -> None:
        path = self.out / SPEC_FILE
        wanted = self.spec
        if force:
            for name in (RESULTS_FILE, *OUTPUT_FILES):
                (self.out / name).unlink(missing_ok=True)
        elif path.exists():
            try:
                found = json.loads(path.read_text())
            except ValueError as exc:
                raise CampaignSpecError(f"{path} is unreadable ({exc}); use --force or "
                                        "another --out") from exc
            if found != wanted:
                raise CampaignSpecError(_spec_diff(path, found, wanted))
            return
        elif self.results.exists():
            raise CampaignSpecError(f"{self.results} exists without {SPEC_FILE}: results of "
                                    "an unknown campaign; use --force or another --out")
        path.write_text(json.dumps(wanted, indent=2) + "\n")

    def _repair_tail(self) -> None:
        """Drop a last line cut short by a hard kill, so appending starts on a fresh line."""
        if not self.results.exists():
            return
        data = self.results.read_bytes()
        if data and not data.endswith(b"\n"):
            with self.results.open("r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)

    def load(self) -> dict[int, dict[str, Any]]:
        """Records by sample index (a later line for the same index wins)."""
        done: dict[int, dict[str, Any]] = {}
        if self.results.exists():
            for line in self.results.read_text().splitlines():
                with contextlib.suppress(ValueError, KeyError, TypeError):
                    rec = json.loads(line)
                    done[int(rec["index"])] = rec
        return done

    @contextlib.contextmanager
    def appender(self) -> Iterator[Callable[[dict[str, Any]], None]]:
        """A function appending one record as a JSON line, flushed at once."""
        with self.results.open("a") as f:
            def append(rec: dict[str, Any]) -> None:
                f.write(json.dumps(rec, allow_nan=False) + "\n")
                f.flush()
            yield append

    def close(self) -> None:
        """Release the folder's lock."""
        self._lock.close()


def _spec_diff(path: Path, found: dict[str, Any], wanted: dict[str, Any]) -> str:
    keys = sorted(k for k in set(found) | set(wanted) if found.get(k) != wanted.get(k))
    diffs = "; ".join(f"{k}: folder has {found.get(k)!r}, asked {wanted.get(k)!r}"
                      for k in keys)
    return (f"{path.parent} holds another campaign ({diffs}); rerun with the same options to "
            "resume, --force to discard its results, or another --out")
