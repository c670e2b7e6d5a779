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


def _probe(longest_ms: float, **per_s: float) -> dict:
    counts = {f"{g:g}": 0.0 for g in GAPS_MS}
    counts.update({k.replace("_", ".").lstrip("g"): v for k, v in per_s.items()})
    return {"seconds": 2.0, "longest_ms": longest_ms, "per_s": counts}


def test_a_period_longer_than_every_stall_is_free_and_one_as_long_is_not():
    from hil.bench.bus.stall_probe import stall_bound

    probe = _probe(2.0, g1=3.0, g2=0.0)  # the longest gap 2 ms: counted past 1 ms, not past 2
    for period, free in ((2.0 + 1e-9, True), (2.0, False), (2.0 - 1e-9, False)):
        assert stall_bound(probe, period_ms=period, run_s=4.0).free is free


def test_stalls_of_two_periods_are_deadlines_lost_whatever_the_code():
    from hil.bench.bus.stall_probe import stall_bound

    probe = _probe(3.0, g0_5=13.0, g1=11.5, g2=11.0)
    b = stall_bound(probe, period_ms=0.5, run_s=4.0)  # x0.2: two periods, 1 ms
    assert not b.free and b.misses_at_least == 46.0 and b.excluded
    # a period of 0.5 ms + 1 ns: two of them exceed 1 ms, the stalls past 2 ms count
    assert stall_bound(probe, period_ms=0.5 + 1e-6, run_s=4.0).misses_at_least == 44.0
    u = stall_bound(probe, period_ms=2.0, run_s=4.0)  # two periods, 4 ms: none past 5 ms
    assert not u.free and u.misses_at_least == 0.0 and not u.excluded
    # past the last gap counted (10 ms): the longest stall alone, when it is that long
    assert stall_bound(_probe(25.0), period_ms=10.0, run_s=5.0).misses_at_least == 2.5
    assert stall_bound(_probe(19.0), period_ms=10.0, run_s=5.0).misses_at_least == 0.0


def test_the_limit_row_names_the_free_scale_and_what_each_session_held():
    from hil.bench.ecu_compare import limit_rows

    probe = _probe(2.33, g0_1=45.5, g0_2=18.5, g0_5=13.0, g1=11.5, g2=11.0)
    sessions = [{"impl": "c", "ok": True, "held_time_scale": 0.02},
                {"impl": "c, busy-poll, spin", "ok": True, "held_time_scale": 0.05},
                {"impl": "model", "ok": False}]
    (row,) = limit_rows(probe, sessions)
    assert row.startswith("| realtime limit (VM) | 0.02 | - |")  # 5 ms > 2.33 ms > 2 ms
    assert "from x0.1 up" in row and "(x0.2: 46)" in row
    assert "held by each session: c 0.02, c, busy-poll, spin 0.05 |" in row
    assert limit_rows(None, sessions) == [
        "| realtime limit (VM) | not measured | - | no stall probe ran |"]
