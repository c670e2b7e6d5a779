import numpy as np
import pytest

from firmware_model.design import design
from firmware_model.discretise import ActuatorSpec, realise
from firmware_model.ranges import (
    InputRanges,
    RangeError,
    frac_bits_for,
    l1_sums,
    physical_bounds,
    shift_for,
    switching_bounds,
)
from plant_sim.sensors import SensorSuite

DC = realise(design(), sensors=SensorSuite(), actuator=ActuatorSpec())
RANGES = InputRanges.of(DC, force_lsb_n=1.0)


def test_input_ranges_are_the_firmware_clamps():
    assert RANGES.lo == (-20000.0, -20000.0, -20000.0, 0.0)
    assert RANGES.hi == (20000.0, 20000.0, 20000.0, 7500.0)


def _worst_case_input(i: int, n: int) -> np.ndarray:
    """Inputs at their range ends with the sign of state i's impulse response: the sequence
    that drives x_i to its bound at step n."""
    g = DC.g_in
    w = np.empty((n, 4))
    power = np.eye(4)
    for k in range(n):  # input applied at step n-1-k reaches x_n through Phi^k
        w[n - 1 - k] = RANGES.mid + RANGES.rad * np.sign((power @ g)[i])
        power = DC.phi @ power
    return w


@pytest.mark.parametrize("i", range(4))
def test_state_bound_is_sound_and_tight(i):
    bound = physical_bounds(DC, RANGES).state[i]
    n = 30_000
    w = _worst_case_input(i, n)
    x = np.zeros(4)
    for k in range(n):
        x = DC.phi @ x + DC.g_in @ w[k] + DC.bias
    assert abs(x[i]) <= bound
    assert abs(x[i]) >= 0.9 * bound  # the worst case is reached: the bound is not loose


def test_random_sequences_stay_within_the_bounds():
    bound = np.array(physical_bounds(DC, RANGES).state)
    rng = np.random.default_rng(0)
    x = np.zeros(4)
    worst = np.zeros(4)
    lo, hi = np.array(RANGES.lo), np.array(RANGES.hi)
    for _ in range(20_000):
        w = np.where(rng.random(4) < 0.5, lo, hi)
        x = DC.phi @ x + DC.g_in @ w + DC.bias
        worst = np.maximum(worst, np.abs(x))
    assert (worst <= bound).all()


def test_unstable_matrix_is_refused():
    with pytest.raises(RangeError, match="not stable"):
        l1_sums(np.array([[1.0001]]), np.ones((1, 1)), np.zeros(1))


@pytest.mark.parametrize(
    ("bound", "bits"),
    [(1.0, 29), (0.5, 30), (0.75, 30), (2**30 - 1, 0), (1e-9, 59)],
)
def test_frac_bits_keep_one_bit_of_headroom(bound, bits):
    f = frac_bits_for(bound)
    assert f == bits
    assert bound * 2.0 ** (f + 1) <= 2**31 - 1 < bound * 2.0 ** (f + 2)


def test_frac_bits_reject_a_zero_bound():
    with pytest.raises(RangeError):
        frac_bits_for(0.0)


def test_shift_keeps_coefficients_in_int32_and_accumulators_in_int64():
    coefs = np.array([0.5, 1e-3])
    sh = shift_for(coefs, np.array([2**30, 2**30]), 0.0)
    assert np.abs(np.round(coefs * 2.0**sh)).max() <= 2**31 - 1
    assert np.abs(np.round(coefs * 2.0 ** (sh + 1))).max() > 2**31 - 1  # the largest shift
    with pytest.raises(RangeError):
        shift_for(np.array([1e30]), np.array([1.0]), 0.0)


def _moved(dc, *, scale: float):
    """``dc`` with its input row and offsets scaled (the same observer dynamics)."""
    return dc._replace(g_in=dc.g_in * scale, bias=dc.bias * scale, u_star=dc.u_star * scale)


def test_the_switching_bound_of_one_table_is_its_own_bound():
    one, own = switching_bounds([DC], RANGES), physical_bounds(DC, RANGES)
    assert np.allclose(one.state, own.state, rtol=1e-12) and one.eta == pytest.approx(own.eta)


def test_the_worst_switching_sequence_reaches_the_switching_bound_and_no_further():
    """Simulated: for state 0 at step n, each earlier sample takes the table and the input
    range ends that push it furthest (the sequence the bound assumes), and a random
    sequence of tables and inputs; the first comes within 10 % of the bound (within 6 % at
    this n), neither leaves."""
    tables = [DC, _moved(DC, scale=1.3), _moved(DC, scale=0.6)]
    bound = switching_bounds(tables, RANGES).state[0]
    assert bound >= physical_bounds(tables[1], RANGES).state[0] * (1 - 1e-12)
    n = 40000
    rows = [np.eye(4)[0]]
    for _ in range(n - 1):
        rows.append(rows[-1] @ DC.phi)  # row 0 of Phi^k
    rng = np.random.default_rng(0)
    worst, rand = np.zeros(4), np.zeros(4)
    for j in range(n):
        p = rows[n - 1 - j]

        def push(t, p=p):
            w = np.where(p @ t.g_in > 0, RANGES.hi, RANGES.lo)
            return p @ (t.g_in @ w + t.bias), t.g_in @ w + t.bias

        worst = DC.phi @ worst + max((push(t) for t in tables), key=lambda r: r[0])[1]
        t = tables[rng.integers(3)]
        rand = DC.phi @ rand + t.g_in @ np.where(rng.random(4) < 0.5, RANGES.lo,
                                                 RANGES.hi) + t.bias
        assert abs(rand[0]) <= bound
    assert 0.9 * bound < worst[0] <= bound  # the rest: lags beyond n (a slow pole)


def test_the_switching_bound_refuses_tables_it_does_not_hold():
    with pytest.raises(RangeError, match="same observer dynamics"):
        switching_bounds([DC, DC._replace(phi=DC.phi * 0.999)], RANGES)
    with pytest.raises(RangeError, match="one sign"):
        switching_bounds([DC, DC._replace(k_i=-DC.k_i)], RANGES)
