"""The benchmark helpers that need no VM: ``ecu_cycle_us`` and the ``hil_vs_pingpong`` summary.

The VM part itself runs only in ``porpoise bench`` (minutes).
"""

import pytest

from hil.bench import _ecu_row, _rss_rows, _vcan_row, bench_ecu_cycle
from hil.bench_vcan import summarise


def test_ecu_cycle_times_the_run_path_per_frame():
    r = bench_ecu_cycle(n=300, repeats=2)
    assert r["frames"] == 300 and r["runs"] == 2
    assert 0 < r["min_us"] <= r["median_us"] < 10_000
    assert "ecu_cycle_us" in _ecu_row(r)


def _raw(pp_before=600.0, pp_after=400.0, hil_ok=True):
    hil = ({"ok": True, "cycles": 10_000, "cycles_per_s": 350.0, "bit_identical_to_cosim": True,
            "peak_rss_mb": 310.0} if hil_ok else {"ok": False, "error": "plant exited with 1"})
    return {"pingpong_before": {"ok": True, "round_trips_per_s": pp_before},
            "pingpong_after": {"ok": True, "round_trips_per_s": pp_after}, "hil": hil}


def test_hil_vs_pingpong_is_the_hil_rate_over_the_mean_pingpong_rate():
    s = summarise(_raw())
    assert s["ratio"] == pytest.approx(350.0 / 500.0)
    assert s["pingpong_runs"] == [600.0, 400.0] and s["peak_rss_mb"] == 310.0
    assert "| hil_vs_pingpong | 0.70 |" in _vcan_row(s)


def test_a_failed_vm_run_is_not_measured_with_its_reason():
    s = summarise(_raw(hil_ok=False))
    assert s["ratio"] is None and "plant exited with 1" in s["reason"]
    assert "not measured" in _vcan_row(s)
    rows = _rss_rows({"peak_rss_mb": 300.0, "peak_rss_mb_subprocesses": 120.0,
                      "peak_rss_mb_vm_hil": None})
    assert len(rows) == 3 and "not measured" in rows[2]
