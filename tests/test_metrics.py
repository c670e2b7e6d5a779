import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.loop.metrics import compute_metrics, porpoising_frequency


def _metrics(z, acc=None, flag=None, tyre=None, force=None, hold=0.0, dt=1e-3, cl=None):
    n = len(z)
    t = np.arange(n) * dt
    return compute_metrics(
        t_s=t, floor_height_m=np.asarray(z, float),
        sprung_accel_mps2=np.zeros(n) if acc is None else np.asarray(acc, float),
        force_n=np.zeros(n) if force is None else np.asarray(force, float),
        floor_cl=np.full(n, 1.9) if cl is None else np.asarray(cl, float),
        stalled=np.zeros(n, bool) if flag is None else np.asarray(flag),
        tyre_force_n=np.ones(n) if tyre is None else np.asarray(tyre, float),
        hold_s=hold, z_stall_m=0.018, cl_max=1.9, g=9.81, ground_impacts=0)


@pytest.mark.parametrize(("zmin", "stalled"), [(0.018, True), (0.018 - 1e-12, True),
                                                (0.018 + 1e-12, False), (0.03, False)])
def test_stall_threshold_is_inclusive(zmin, stalled):
    m = _metrics([0.03, zmin, 0.03])
    assert m.stalled is stalled
    assert m.margin_to_stall_m == pytest.approx(zmin - 0.018)


def test_hold_is_excluded_but_force_and_lift_off_cover_the_whole_run():
    z = [0.01] * 10 + [0.03] * 10
    m = _metrics(z, force=[9000.0] + [0.0] * 19, tyre=[-1.0] + [1.0] * 19, hold=0.01)
    assert m.min_floor_height_m == 0.03 and not m.stalled
    assert m.max_force_n == 9000.0
    assert m.tyre_lift_off and m.tyre_lift_off_time_s == 0.0


@pytest.mark.parametrize(("tyre", "lifted"), [(0.0, True), (-1e-9, True), (1e-9, False)])
def test_lift_off_boundary(tyre, lifted):
    assert _metrics([0.03, 0.03], tyre=[1.0, tyre]).tyre_lift_off is lifted


def test_frequency_needs_three_onsets():
    t = np.arange(1000) * 1e-3
    flag = np.zeros(1000, bool)
    flag[[100, 300]] = True
    assert porpoising_frequency(t, flag) == (2, None)
    flag[500] = True
    n, f = porpoising_frequency(t, flag)
    assert n == 3 and f == pytest.approx(1 / 0.2)


@given(freq=st.floats(1.0, 20.0), duty=st.floats(0.1, 0.9))
def test_frequency_of_a_square_wave(freq, duty):
    t = np.arange(50_000) * 1e-4
    flag = (t * freq) % 1.0 < duty
    n, f = porpoising_frequency(t, flag)
    assert f == pytest.approx(freq, rel=2e-3)
    assert n >= 3


def test_accel_amplitude_is_peak_magnitude_in_g():
    m = _metrics([0.03] * 3, acc=[0.0, -9.81 * 1.6, 9.81])
    assert m.accel_amplitude_g == pytest.approx(1.6)


@pytest.mark.parametrize("mask,runs", [([], []), ([0], []), ([1], [(0, 1)]),
                                       ([1, 1, 0, 1], [(0, 2), (3, 4)]),
                                       ([0, 1, 1, 1, 0, 0, 1], [(1, 4), (6, 7)]),
                                       ([1] * 5, [(0, 5)])])
def test_true_runs_finds_every_maximal_run(mask, runs):
    from hil.loop.metrics import true_runs

    assert true_runs(np.array(mask, dtype=bool)) == runs


def test_floor_cl_mean_and_given_up_on_a_hand_made_trace():
    """The mean covers the trace after the hold, every sample alike; what is given up is
    measured against C_L_max (1.9 here)."""
    cl = [0.1] * 10 + [1.9, 0.5, 1.9, 0.5, 1.9, 1.9, 1.9, 1.9, 1.9, 1.9]  # a stall burst
    m = _metrics([0.03] * 20, cl=cl, hold=0.01)
    assert m.floor_cl_mean == pytest.approx(16.2 / 10)
    assert m.floor_cl_given_up == pytest.approx(1 - 1.62 / 1.9)
    at_peak = _metrics([0.023] * 5, cl=[1.9] * 5)
    assert at_peak.floor_cl_mean == 1.9 and at_peak.floor_cl_given_up == 0.0
