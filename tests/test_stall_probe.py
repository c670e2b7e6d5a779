"""The bench's stall probe (hil/bench/bus/stall_probe.py): what it counts and its row."""

from __future__ import annotations

import numpy as np

from hil.bench.bus.stall_probe import GAPS_MS, _spin, stall_probe, stall_row


def test_every_gap_past_a_limit_is_counted_and_the_longest_is_kept():
    limits = np.array([-1, 10**12], dtype=np.int64)  # every gap is past -1 ns, none past 1000 s
    counts = np.zeros(2, dtype=np.int64)
    longest = _spin(5_000_000, limits, counts)
    assert counts[0] > 1000 and counts[1] == 0  # a read takes far less than 5 us
    assert 0 <= longest < 5_000_000


def test_the_probe_reports_each_period_and_its_row_says_so():
    probe = stall_probe(seconds=0.05)
    assert list(probe["per_s"]) == [f"{g:g}" for g in GAPS_MS]
    assert all(v >= 0 for v in probe["per_s"].values())
    counts = list(probe["per_s"].values())
    assert counts == sorted(counts, reverse=True)  # a gap past 1 ms is past 0.5 ms too
    row = stall_row("here", probe)
    assert row.startswith("| stalls (here) | longest ") and "> 0.1 ms " in row
    assert stall_row("there", None) == "| stalls (there) | not measured | - | - |"
