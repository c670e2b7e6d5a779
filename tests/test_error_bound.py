"""The fixed-against-float bound: l1 gains against brute force, and a gate that can fail."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.calibration import shipped_calibration
from firmware_model.design import design
from firmware_model.error_bound import (
    CHANNELS,
    ErrorSystem,
    l1_gains,
    peak_gains,
    rounding_magnitudes,
    worst_gains,
)

TOY_M = np.array([[0.9, 0.3, 0.0], [-0.3, 0.9, 0.1], [0.0, 0.0, 0.5]])
TOY_C = np.array([[1.0, 0.0, -2.0], [0.0, 1.0, 0.0]])
TOY_B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
TOY_ENTRY = np.array([[0.0], [1.0], [1.0]])


def toy() -> ErrorSystem:
    return ErrorSystem(m=TOY_M, c=TOY_C, inject=TOY_B, entry=TOY_ENTRY, phi=np.eye(1) * 0.5)


def impulse(m: np.ndarray, c: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """``h[k] = C M^k b`` for k < n, shape (n, outputs)."""
    out, x = np.empty((n, c.shape[0])), b.copy()
    for k in range(n):
        out[k] = c @ x
        x = m @ x
    return out


def run(m: np.ndarray, c: np.ndarray, b: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Outputs of ``e+ = M e + b d`` from rest, one row per sample after each input."""
    e, ys = np.zeros(m.shape[0]), []
    for dk in d:
        e = m @ e + b @ dk
        ys.append(c @ e)
    return np.array(ys)


N = 600  # 0.95^600 < 1e-13: the toy's tail is negligible


@pytest.mark.parametrize("out", [0, 1])
@pytest.mark.parametrize("ch", [0, 1])
def test_the_l1_gain_is_attained_by_the_sign_of_the_impulse_response(out, ch):
    gains = l1_gains(toy())
    h = impulse(TOY_M, TOY_C, TOY_B[:, ch], N)[:, out]
    d = np.zeros((N, 2))
    d[:, ch] = np.sign(h[::-1])  # the input k samples before the end meets h[k]
    y = run(TOY_M, TOY_C, TOY_B, d)[-1, out]
    assert abs(y) == pytest.approx(gains[out, ch], rel=1e-9)
    assert gains[out, ch] == pytest.approx(np.abs(h).sum(), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=2 * 80, max_size=2 * 80))
def test_no_bounded_input_exceeds_the_l1_bound(values):
    d = np.array(values).reshape(80, 2)
    y = run(TOY_M, TOY_C, TOY_B, d)
    bound = l1_gains(toy()) @ np.ones(2)
    assert np.all(np.abs(y) <= bound * (1 + 1e-12))


def test_the_peak_gain_is_the_largest_sample_of_the_entry_response():
    h = impulse(TOY_M, TOY_C, TOY_ENTRY[:, 0], N + 1)
    assert peak_gains(toy())[:, 0] == pytest.approx(np.abs(h).max(axis=0), rel=1e-12)


@pytest.fixture(scope="module")
def shipped():
    d, cal = design(), shipped_calibration()
    from firmware_model.error_bound import error_system

    return error_system(d, cal), worst_gains([d], [cal]), rounding_magnitudes(cal)


def _worst_case(system: ErrorSystem, ch: int, out: int, magnitude: float) -> float:
    """The output after the sign-of-impulse-response sequence of ``magnitude`` on ``ch``."""
    h = impulse(system.m, system.c, system.inject[:, ch], 40_000)[:, out]
    d = np.zeros((h.size, system.inject.shape[1]))
    d[:, ch] = magnitude * np.sign(h[::-1])
    e = np.zeros(system.m.shape[0])
    for dk in d:
        e = system.m @ e + system.inject @ dk
    return float(system.c[out] @ e)


def test_the_command_rounding_bound_is_reached_and_one_more_lsb_breaks_it(shipped):
    """The half force count of the command's rounding, worst-case in sign, reaches its share
    of the force bound; a firmware rounding one count worse exceeds it."""
    system, gains, mags = shipped
    ch, force = CHANNELS.index("command"), 1
    share = gains.l1[force, ch] * mags[ch]
    reached = abs(_worst_case(system, ch, force, mags[ch]))
    assert reached == pytest.approx(share, rel=1e-6)
    assert abs(_worst_case(system, ch, force, mags[ch] + 1.0)) > share + 1.0


def test_the_shipped_rounding_magnitudes_are_half_lsbs(shipped):
    cal = shipped_calibration()
    _, _, mags = shipped
    fx = np.array(cal.state_frac_bits, dtype=float)
    assert mags[:4] == pytest.approx(0.5 * 2.0**-fx)
    assert 0.5 < mags[CHANNELS.index("command")] < 0.5 + 1e-3  # half a newton, plus eta_hi's
    assert mags[CHANNELS.index("acc_adc")] == mags[CHANNELS.index("pot_adc")] == 1.0
