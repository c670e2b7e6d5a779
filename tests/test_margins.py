"""The robustness margins of ``porpoise check`` against independent computations.

The margins come from the eigenvalues of :func:`discrete_closed_loop` with a perturbed
actuator; here they are checked against python-control closing the loop broken at the
actuator (its own interconnection and poles), against python-control's crossover search,
and on a loop whose margins are known in closed form.
"""

import dataclasses
import math

import control
import numpy as np
import pytest

from firmware_model.calibration import shipped_calibration
from firmware_model.checks import quantised_realisation
from firmware_model.design import design
from firmware_model.errors import MarginError
from firmware_model.loop_analysis import discrete_closed_loop, spectral_radius
from firmware_model.margins import (
    frequency_domain_margins,
    loop_at_actuator,
    margins_check,
    stable_gain_range,
    tolerated_extra_delay,
)

TS = 1e-4


@pytest.fixture(scope="module")
def loop():
    d = design()
    cal = shipped_calibration()
    return d, quantised_realisation(d, cal), cal.delay


@pytest.fixture(scope="module")
def report(loop):
    d, r, delay = loop
    return margins_check(d, r, ts=TS, delay=delay)


def _delay_line(e: int) -> control.StateSpace:
    """``z^-e`` as a discrete system (identity for e = 0)."""
    if e == 0:
        return control.ss([], [], [], [[1.0]], TS)
    return control.ss(control.tf([1.0], [1.0] + [0.0] * e, TS))


def _closed_by_python_control(loop_l: control.StateSpace, *, gain: float, extra: int) -> float:
    closed = control.feedback(gain * _delay_line(extra) * loop_l, 1)
    return float(np.abs(control.poles(closed)).max())


@pytest.mark.parametrize(("gain", "extra"), [(1.0, 0), (0.5, 0), (3.0, 2), (1.0, 40), (0.3, 0),
                                             (8.0, 0), (1.0, 300)])
def test_the_perturbed_loop_is_python_controls_feedback_of_the_broken_loop(loop, gain, extra):
    d, r, delay = loop
    ours = spectral_radius(discrete_closed_loop(d, r, ts=TS, delay=delay, gain=gain,
                                                extra_delay=extra))
    theirs = _closed_by_python_control(loop_at_actuator(d, r, ts=TS, delay=delay), gain=gain,
                                       extra=extra)
    assert ours == pytest.approx(theirs, abs=1e-9)


def test_the_nominal_perturbation_is_the_checked_loop(loop):
    d, r, delay = loop
    a = discrete_closed_loop(d, r, ts=TS, delay=delay)
    b = discrete_closed_loop(d, r, ts=TS, delay=delay, gain=1.0, extra_delay=0)
    np.testing.assert_array_equal(a, b)


def test_the_delay_margin_is_the_first_unstable_delay_less_one(loop, report):
    d, r, delay = loop
    extra = report["extra_delay_samples"]
    assert extra is not None and extra >= 1
    loop_l = loop_at_actuator(d, r, ts=TS, delay=delay)
    assert _closed_by_python_control(loop_l, gain=1.0, extra=extra) < 1.0
    assert _closed_by_python_control(loop_l, gain=1.0, extra=extra + 1) > 1.0
    assert math.ceil(report["frequency_domain"]["delay_margin_samples"]) - 1 == extra


def test_the_gain_range_ends_are_critical_gains_of_the_nyquist_plot(loop, report):
    d, r, delay = loop
    low, high = report["gain_range"]
    assert low is not None and high is not None and low < 1.0 < high
    critical = report["frequency_domain"]["critical_gains"]
    for end in (low, high):
        assert min(abs(end - c) / c for c in critical) < 1e-3
    loop_l = loop_at_actuator(d, r, ts=TS, delay=delay)
    for end, inside, outside in ((low, 1.001, 0.999), (high, 0.999, 1.001)):
        assert _closed_by_python_control(loop_l, gain=end * inside, extra=0) < 1.0
        assert _closed_by_python_control(loop_l, gain=end * outside, extra=0) > 1.0
    assert report["gain_range_db"] == pytest.approx([20 * math.log10(low),
                                                     20 * math.log10(high)])


def test_the_shipped_design_signs_off(report):
    assert report["passed"] is True and all(report["checks"].values())
    low_db, high_db = report["gain_range_db"]
    assert -low_db >= 6.0 and high_db >= 6.0


def test_frequency_margins_of_a_loop_known_in_closed_form():
    # L(z) = K / (z - 1): closed-loop pole 1 - K, unstable beyond K = 2 (z = -1); the gain
    # crossover at |e^{jw} - 1| = K, phase margin pi/2 - w/2; with z^-e: z^(e+1) - z^e + K.
    k = 0.1
    lp = control.ss(control.tf([k], [1.0, -1.0], TS))
    rep = frequency_domain_margins(lp)
    assert min(abs(g - 2.0 / k) for g in rep["critical_gains"]) < 1e-3 * 2.0 / k
    w = 2.0 * math.asin(k / 2.0)
    assert rep["delay_margin_samples"] == pytest.approx((math.pi / 2 - w / 2) / w, rel=1e-3)
    first_unstable = next(e for e in range(1, 100)
                          if np.abs(np.roots([1.0, -1.0] + [0.0] * (e - 1) + [k])).max() > 1.0)
    assert first_unstable == math.ceil(rep["delay_margin_samples"])


def test_a_controller_with_three_times_the_gain_fails_sign_off(loop, report):
    # commands three times larger, while the observer divides its knowledge of them by three:
    # the loop is the nominal one with an actuator gain of 3, so its range is the nominal / 3
    d, r, delay = loop
    hot = dataclasses.replace(r, k_s=r.k_s * 3.0, k_i=r.k_i * 3.0, g_act=r.g_act / 3.0,
                              g_meas=r.g_meas / 3.0)
    rep = margins_check(d, hot, ts=TS, delay=delay)
    assert rep["gain_range"] == pytest.approx([g / 3.0 for g in report["gain_range"]], rel=1e-6)
    assert rep["gain_range_db"][1] < 6.0
    assert rep["passed"] is False and rep["checks"]["gain_high"] is False
    assert rep["checks"]["gain_low"] is True and rep["checks"]["cross_check"] is True


def test_an_unstable_nominal_loop_has_no_margin(loop):
    d, r, delay = loop
    bad = dataclasses.replace(r, k_s=r.k_s * 10.0, k_i=r.k_i * 10.0)
    with pytest.raises(MarginError, match="unstable"):
        tolerated_extra_delay(d, bad, ts=TS, delay=delay)
    with pytest.raises(MarginError, match="unstable"):
        stable_gain_range(d, bad, ts=TS, delay=delay)
