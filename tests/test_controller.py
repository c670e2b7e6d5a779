import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.calibration import shipped_calibration
from firmware_model.controller import (
    Diag,
    Mode,
    fw_init,
    fw_mode,
    fw_reset,
    fw_step,
)
from firmware_model.design import design
from firmware_model.discretise import ActuatorSpec, realise
from firmware_model.fixed import COUNTER_MAX
from firmware_model.float_controller import float_init, float_step
from plant_sim.sensors import SensorSuite
from tests.pure_run import assert_pure_file_passes

CAL = shipped_calibration()
ROOT = Path(__file__).resolve().parents[1]
REST = (2000, 3748)  # +1 g and the pot near the design equilibrium


def _run(seq, state=None):
    if state is None:
        state, k = fw_init(CAL)
    else:
        k = CAL.coefficients()
    return np.array([fw_step(state, a, p, k) for a, p in seq]), state


def _random_seq(n, seed):
    rng = np.random.default_rng(seed)
    acc = np.clip(2000 + rng.normal(0, 300, n), -20000, 20000).astype(int)
    pot = np.clip(3748 + rng.normal(0, 200, n), 0, 7500).astype(int)
    acc[::997] = 32767  # some out-of-range inputs
    pot[::1009] = -5
    return list(zip(acc.tolist(), pot.tolist(), strict=True))


def test_warm_up_is_passive_then_bumpless():
    out, state = _run([REST] * (CAL.warmup + 50))
    assert np.all(out[: CAL.warmup] == 0)
    assert out[CAL.warmup] in (-1, 0, 1)  # bumpless: the first command is the passive 0 N
    assert fw_mode(state, CAL.coefficients()) == Mode.RUN


def test_step_is_deterministic_and_reset_equals_init():
    seq = _random_seq(CAL.warmup + 3000, 4)
    a, state = _run(seq)
    b, _ = _run(seq)
    np.testing.assert_array_equal(a, b)
    fw_reset(state)
    fresh, _ = fw_init(CAL)
    for name in ("s", "eta", "u_hist", "ticks", "diag"):  # all but the scratch space
        np.testing.assert_array_equal(getattr(state, name), getattr(fresh, name))
    c, _ = _run(seq, state)
    np.testing.assert_array_equal(a, c)


def test_the_mode_turns_run_after_exactly_the_warm_up():
    seq = _random_seq(CAL.warmup + 300, 5)
    state, k = fw_init(CAL)
    for i, (acc, pot) in enumerate(seq):
        fw_step(state, acc, pot, k)
        assert fw_mode(state, k) == (Mode.RUN if i + 1 >= CAL.warmup else Mode.WARMUP), i
    assert state.diag[Diag.STORE_SATURATIONS] == 0


@pytest.mark.parametrize(
    ("raw", "clamped"),
    [((32767, 3748), (20000, 3748)), ((-32768, 3748), (-20000, 3748)),
     ((20001, 3748), (20000, 3748)), ((2000, -1), (2000, 0)), ((2000, 7501), (2000, 7500)),
     ((2000, 65535), (2000, 7500)), ((-20001, -32768), (-20000, 0))],
)
def test_out_of_range_inputs_act_as_their_range_ends(raw, clamped):
    warm = [REST] * (CAL.warmup + 10)
    a, sa = _run([*warm, raw, REST, REST])
    b, sb = _run([*warm, clamped, REST, REST])
    np.testing.assert_array_equal(a, b)
    assert sa.diag[Diag.INPUT_CLAMPS] == 1 and sb.diag[Diag.INPUT_CLAMPS] == 0


@pytest.mark.parametrize("ticks", [COUNTER_MAX - 3, COUNTER_MAX - 1, COUNTER_MAX])
def test_ticks_and_diagnostic_counters_saturate_and_the_firmware_keeps_running(ticks):
    """A uint32 tick count wraps after 4.97 days at 10 kHz and would re-enter the warm-up;
    it saturates instead, as the diagnostic counters do, and nothing else changes."""
    seq = [(32767, 3748), (2000, -1), (1990, 3749), (2005, 3747), (32767, 65535)] * 2
    warm = [REST] * (CAL.warmup + 5)
    _, ref_state = _run(warm)
    ref_out, _ = _run(seq, ref_state)
    state, k = fw_init(CAL)
    _run(warm, state)
    state.ticks[0] = ticks
    state.diag[:] = COUNTER_MAX - 1
    out, _ = _run(seq, state)
    np.testing.assert_array_equal(out, ref_out)
    assert state.ticks[0] == COUNTER_MAX and fw_mode(state, k) == Mode.RUN
    assert state.diag[Diag.INPUT_CLAMPS] == COUNTER_MAX
    assert state.diag[Diag.STORE_SATURATIONS] == COUNTER_MAX - 1  # never counted


@settings(max_examples=60, deadline=None)
@given(seq=st.lists(st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31)),
                    min_size=1, max_size=200), start=st.integers(0, 12000))
def test_force_never_exceeds_the_limit_for_any_input(seq, start):
    state, k = fw_init(CAL)
    state.ticks[0] = start
    for a, p in seq:
        u = fw_step(state, a, p, k)
        assert -CAL.u_lim <= u <= CAL.u_lim
    assert state.diag[Diag.STORE_SATURATIONS] == 0
    assert abs(state.eta[0]) <= CAL.eta_max


def test_anti_windup_freezes_the_integrator_while_saturated():
    state, _ = fw_init(CAL)
    _run([REST] * CAL.warmup, state)
    out, _ = _run([(2000, 0)] * 20000, state)  # pot pinned at full compression
    assert np.abs(out[-5000:]).max() == CAL.u_lim  # saturated
    eta_sat = state.eta[0]
    _run([(2000, 0)] * 5000, state)
    assert state.eta[0] == eta_sat  # frozen: no wind-up
    assert state.diag[Diag.OUTPUT_SATURATIONS] > 0


@pytest.mark.parametrize("kind", ["float", "fixed"])
def test_anti_windup_in_closed_loop_recovers_without_overshoot(kind):
    # An 8 kN actuator cannot hold the car down at standstill (8.58 kN needed): the command
    # saturates for seconds; once the downforce helps, the controller must take over without
    # the overshoot a wound-up integrator would cause.
    from hil.loop.simulation import ControllerKind, SimConfig, simulate
    from plant_sim.scenarios import parse_scenario

    r = simulate(SimConfig(profile=parse_scenario("max-accel"), controller=ControllerKind(kind),
                           actuator=ActuatorSpec(force_limit_n=8000.0)))
    saturated = np.abs(r.force_n) >= 8000.0 - 0.5
    assert saturated.sum() * 1e-4 > 2.0
    assert r.metrics.min_floor_height_m > 0.020
    assert abs(r.metrics.final_floor_height_m - 0.023) < 1e-5


def test_fixed_point_observer_stays_within_the_derived_error_bound():
    from firmware_model.ranges import InputRanges, observer_error_bound

    dc = realise(design(), sensors=SensorSuite(), actuator=ActuatorSpec())
    eff = CAL.effective()
    lsb = 2.0 ** -np.array(CAL.state_frac_bits, dtype=float)
    bound = observer_error_bound(dc, eff, InputRanges.of(dc, force_lsb_n=1.0), lsb=lsb)
    rng = np.random.default_rng(5)
    fs = float_init()
    state, k = fw_init(CAL)
    worst = np.zeros(4)
    for n in range(CAL.warmup):  # warm-up: both see the same inputs and the same 0 N force
        a = int(rng.integers(-20000, 20001)) if n % 50 == 0 else int(rng.normal(2000, 500))
        p = int(rng.integers(0, 7501)) if n % 70 == 0 else int(rng.normal(3748, 300))
        fw_step(state, a, p, k)
        float_step(fs, a, p, dc)
        worst = np.maximum(worst, np.abs(state.s * lsb - fs.xhat))
    assert (worst <= bound).all(), (worst, bound)
    assert worst.max() > 0  # the two do differ: the bound is not vacuous on a zero error


PURE_STEP = """
import json, sys
import numpy as np
from firmware_model.calibration import shipped_calibration
from firmware_model.controller import fw_init, fw_step
seq = json.loads(sys.stdin.read())
state, k = fw_init(shipped_calibration())
out = [int(fw_step(state, a, p, k)) for a, p in seq]
print(json.dumps({"out": out, "s": [int(v) for v in state.s], "eta": int(state.eta[0]),
                  "diag": [int(v) for v in state.diag]}))
"""


def test_compiled_step_is_bit_identical_to_the_pure_python_step():
    seq = _random_seq(CAL.warmup + 4000, 11)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    p = subprocess.run([sys.executable, "-c", PURE_STEP], input=json.dumps(seq), env=env,
                       capture_output=True, text=True, check=True)
    pure = json.loads(p.stdout)
    out, state = _run(seq)
    assert out.tolist() == pure["out"]
    assert state.s.tolist() == pure["s"] and int(state.eta[0]) == pure["eta"]
    assert state.diag.tolist() == pure["diag"]


def test_no_overflow_on_python_ints_for_any_input_sequence():
    assert_pure_file_passes("tests/pure/test_firmware_on_python_ints.py")
