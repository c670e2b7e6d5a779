"""The fixed-point design of a controller of any size (:mod:`firmware_model.mimo`): the
quarter car's formats and integers exactly, and the half car's
(:mod:`firmware_model.half_counts`)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.design import design
from firmware_model.discretise import ActuatorSpec, realise
from firmware_model.formats import formats_for, quantised_fields
from firmware_model.half_counts import half_fixed_point, half_mimo, realisation_of
from firmware_model.half_design import design_half
from firmware_model.half_loop import half_discrete_closed_loop, half_realise
from firmware_model.loop_analysis import spectral_radius
from firmware_model.mimo import (
    MimoError,
    mimo_bounds,
    mimo_formats,
    mimo_from_discrete,
    quantise_mimo,
)
from firmware_model.ranges import HEADROOM_BITS, InputRanges, physical_bounds
from plant_sim.sensors import SensorSuite

ACT = ActuatorSpec()
QUARTER = realise(design(), sensors=SensorSuite(), actuator=ACT)
HALF = design_half()
HALF_R = half_realise(HALF)
INT32 = 2**31 - 1


def test_the_quarter_cars_formats_are_its_own():
    """One analysis for both cars: on the quarter car's realisation it chooses the
    quarter car's formats, bit for bit."""
    theirs = formats_for([QUARTER], actuator=ACT)
    ours = mimo_formats(mimo_from_discrete(QUARTER, actuator=ACT))
    assert ours.state_frac_bits == theirs.state_frac_bits
    assert ours.eta_frac_bits == (theirs.eta_frac_bits,)
    assert ours.eta_hi_max == (theirs.eta_hi_max,)
    assert ours.obs_shift == theirs.obs_shift
    assert ours.u_shift == (theirs.u_shift,) and ours.e_shift == (theirs.e_shift,)


def test_the_quarter_cars_integers_are_its_own():
    fmt = formats_for([QUARTER], actuator=ACT)
    theirs = quantised_fields(QUARTER, fmt, actuator=ACT)
    c = mimo_from_discrete(QUARTER, actuator=ACT)
    ours = quantise_mimo(c, mimo_formats(c))
    for name in ("a", "b", "bias"):
        assert ours[name] == theirs[name], name
    assert ours["ks"] == (theirs["ks"],) and ours["ki"] == ((theirs["ki"],),)
    assert ours["u0"] == (theirs["u0"],) and ours["ce"] == (theirs["ce"],)
    assert ours["e0"] == (theirs["e0"],) and ours["eta_max"] == (theirs["eta_max"],)
    assert ours["u_lim"] == theirs["u_lim"] and ours["er"] == ((),)


def test_the_quarter_cars_bounds_are_its_own():
    c = mimo_from_discrete(QUARTER, actuator=ACT)
    theirs = physical_bounds(QUARTER, InputRanges.of(QUARTER, force_lsb_n=ACT.lsb_n))
    ours = mimo_bounds(c)
    np.testing.assert_allclose(ours.state, theirs.state, rtol=1e-12)
    np.testing.assert_allclose(ours.eta, [theirs.eta], rtol=1e-12)


def test_the_half_cars_counts_realisation_is_its_float_loops():
    """Raw counts in, the same next estimate as the float loop's conversions and observer
    (``hil.half.closed_loop``'s ``_measure``: counts to metres and m/s^2 less the design
    point's readings)."""
    s = SensorSuite().constants(dt_s=HALF_R.ts)
    c_car = HALF.inputs.params.constants()
    c = half_mimo(HALF, HALF_R)
    rng = np.random.default_rng(4)
    op = HALF.op
    for _ in range(20):
        xh = rng.normal(size=8) * 1e-3
        u_act, u_meas = rng.uniform(-2e4, 2e4, 2), rng.uniform(-2e4, 2e4, 2)
        acc = rng.integers(-s.acc_max, s.acc_max, 2)
        pot = rng.integers(0, s.pot_max, 2)
        y = np.concatenate([acc * s.acc_lsb - s.g - op.y_star[:2],
                            pot * s.pot_lsb - s.pot_offset
                            + np.array([c_car.front.ls, c_car.rear.ls]) - op.y_star[2:]])
        physical = (HALF_R.phi @ xh + HALF_R.g_act @ (u_act - op.u_star_n)
                    + HALF_R.g_meas @ (u_meas - op.u_star_n) + HALF_R.g_y @ y)
        counts = c.phi @ xh + c.g_in @ np.concatenate([u_act, u_meas, acc, pot]) + c.bias
        np.testing.assert_allclose(counts, physical, rtol=1e-9, atol=1e-12)


def test_the_half_cars_integers_fit_and_their_accumulators_cannot_overflow():
    """Every coefficient in int32; each accumulator's worst case (the integers times the
    proven operand bounds) below ``2^(63 - headroom)``."""
    fp = half_fixed_point(HALF, HALF_R)
    f = fp.fields
    for name in ("a", "b", "ks", "ki", "ce", "er"):
        assert all(abs(v) <= INT32 for row in f[name] for v in row), name
    b = mimo_bounds(fp.float_ctrl,
                    rounding_lsb=2.0 ** -np.array(fp.formats.state_frac_bits, dtype=float))
    s_max = b.state * 2.0 ** np.array(fp.formats.state_frac_bits)
    limit = 2.0 ** (63 - HEADROOM_BITS)
    for i in range(8):
        ops = np.concatenate([s_max, fp.float_ctrl.max_abs])
        worst = np.abs(np.concatenate([f["a"][i], f["b"][i]])) @ ops + abs(f["bias"][i])
        assert worst < limit, i
    for j in range(2):
        ops = np.concatenate([s_max, fp.formats.eta_hi_max])
        assert np.abs(np.concatenate([f["ks"][j], f["ki"][j]])) @ ops + abs(f["u0"][j]) < limit
    for m in range(2):
        ops = np.concatenate([s_max, [fp.float_ctrl.ref_max]])
        assert np.abs(np.concatenate([f["ce"][m], f["er"][m]])) @ ops + abs(f["e0"][m]) < limit


def test_the_half_cars_loop_closed_with_its_integers_is_stable():
    """The loop of the nominal car with the controller the integers stand for: stable, its
    spectral radius within 1e-8 of the floats' (measured 3.5e-10 apart)."""
    fp = half_fixed_point(HALF, HALF_R)
    quantised = realisation_of(fp.effective, HALF_R)
    rho_q = spectral_radius(half_discrete_closed_loop(HALF, quantised, delay=1))
    rho_f = spectral_radius(half_discrete_closed_loop(HALF, HALF_R, delay=1))
    assert rho_q < 1 and abs(rho_q - rho_f) < 1e-8


def test_a_realisation_whose_dimensions_disagree_is_refused():
    c = half_mimo(HALF, HALF_R)
    with pytest.raises(MimoError, match="dimensions"):
        type(c)(**{**c.__dict__, "k_i": np.eye(3)})
