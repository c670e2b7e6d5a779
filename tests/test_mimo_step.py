"""The firmware's step for a controller of any size (:mod:`firmware_model.mimo_step`): the
quarter car's step bit for bit on its shipped calibration, and the half car's tables."""

from __future__ import annotations

import numpy as np

from firmware_model.calibration import shipped_calibration
from firmware_model.controller import Diag, fw_init, fw_reset, fw_step_many
from firmware_model.half_counts import half_fixed_point
from firmware_model.half_design import design_half
from firmware_model.half_loop import half_realise
from firmware_model.mimo_step import (
    MimoTables,
    mimo_init,
    mimo_reset,
    mimo_run,
    mimo_tables,
)

I64 = np.int64


def _quarter_tables(k) -> MimoTables:
    """The shipped calibration's coefficients as the generic step's tables (this test's
    own translation of the quarter car's fields)."""
    def a(*v):
        return np.ascontiguousarray(np.array(v, dtype=I64))

    return MimoTables(a=a(*k.a), b=a(*k.b), bias=a(*k.bias), sh_x=a(*k.sh_x), ks=a(k.ks),
                      ki=a([k.ki]), u0=a(k.u0), sh_u=a(k.sh_u), ce=a(k.ce),
                      er=np.zeros((1, 0), I64), e0=a(k.e0), sh_e=a(k.sh_e),
                      eta_max=a(k.eta_max), eta_extra=int(k.eta_extra), u_lim=int(k.u_lim),
                      y_lo=a(-k.acc_max, 0), y_hi=a(k.acc_max, k.pot_max),
                      warmup=int(k.warmup), delay=int(k.delay), sweeps=1)


def _counts(n: int, k, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A random walk of both sensors' counts with excursions beyond their ranges (clamps)
    and swings large enough to saturate the command."""
    rng = np.random.default_rng(seed)
    acc = np.cumsum(rng.normal(0, 0.02 * k.acc_max, n)).astype(I64)
    pot = (k.pot_max // 2 + np.cumsum(rng.normal(0, 0.01 * k.pot_max, n))).astype(I64)
    acc[rng.integers(0, n, 50)] = 3 * k.acc_max
    pot[rng.integers(0, n, 50)] = -5
    return acc, pot


def test_on_the_quarter_cars_calibration_it_is_the_quarter_cars_step():
    cal = shipped_calibration()
    state, k = fw_init(cal)
    fw_reset(state)
    n = k.warmup + 40_000
    acc, pot = _counts(n, k, seed=3)
    theirs = np.zeros(n, I64)
    fw_step_many(state, acc, pot, k, theirs)
    tables = _quarter_tables(k)
    st = mimo_init(tables)
    mimo_reset(st)
    ours = np.zeros((n, 1), I64)
    mimo_run(st, np.ascontiguousarray(np.column_stack([acc, pot])), np.zeros((n, 1), I64),
             tables, ours)
    np.testing.assert_array_equal(ours[:, 0], theirs)
    np.testing.assert_array_equal(st.s, state.s)
    np.testing.assert_array_equal(st.eta, state.eta)
    np.testing.assert_array_equal(st.diag, state.diag)
    assert state.diag[Diag.OUTPUT_SATURATIONS] > 0 and state.diag[Diag.INPUT_CLAMPS] > 0


def test_the_half_cars_first_commands_after_its_warm_up_are_passive():
    """Two coupled integrators: the Gauss-Seidel preset puts both first RUN commands within
    a count of 0 N, whatever the estimate the warm-up left."""
    d = design_half()
    fp = half_fixed_point(d, half_realise(d))
    tables = mimo_tables(fp.fields, warmup=200, delay=1)
    lo, hi = tables.y_lo, tables.y_hi
    rng = np.random.default_rng(1)
    for _ in range(5):
        st = mimo_init(tables)
        mimo_reset(st)
        y = rng.integers(lo + (hi - lo) // 3, hi - (hi - lo) // 3, size=(201, 4)).astype(I64)
        out = np.zeros((201, 2), I64)
        mimo_run(st, np.ascontiguousarray(y), np.zeros((201, 2), I64), tables, out)
        assert np.all(out[:200] == 0)
        assert np.all(np.abs(out[200]) <= 1), out[200]
        assert np.any(st.eta != 0)


def test_no_overflow_on_python_ints_for_any_input_sequence():
    """The half car's tables on Python ints (``tests/pure/test_mimo_on_python_ints.py``):
    every intermediate within its word, no store saturated."""
    from tests.pure_run import assert_pure_file_passes

    assert_pure_file_passes("tests/pure/test_mimo_on_python_ints.py")


PURE_HALF = """
import json, sys
import numpy as np
from firmware_model.half_counts import half_fixed_point
from firmware_model.half_design import design_half
from firmware_model.half_loop import half_realise
from firmware_model.mimo_step import mimo_init, mimo_run, mimo_tables
d = design_half()
k = mimo_tables(half_fixed_point(d, half_realise(d)).fields, warmup=200, delay=1)
y, ref = (np.array(a, dtype=np.int64) for a in json.loads(sys.stdin.read()))
st = mimo_init(k)
out = np.zeros((y.shape[0], 2), np.int64)
mimo_run(st, y, ref, k, out)
print(json.dumps({"out": out.tolist(), "s": st.s.tolist(), "eta": st.eta.tolist(),
                  "diag": st.diag.tolist()}))
"""


def test_on_the_half_cars_tables_the_compiled_step_is_the_pure_python_step():
    """The same source compiled and as plain Python (``NUMBA_DISABLE_JIT``), the half car's
    tables, a random walk of counts and set points: every command and the final state equal."""
    import json
    import os
    import subprocess
    import sys

    d = design_half()
    k = mimo_tables(half_fixed_point(d, half_realise(d)).fields, warmup=200, delay=1)
    rng = np.random.default_rng(8)
    n = 3000
    mid, half = (k.y_lo + k.y_hi) // 2, (k.y_hi - k.y_lo) // 2
    y = np.clip(mid + np.cumsum(rng.normal(0, 0.01, (n, 4)) * half, axis=0).astype(I64),
                k.y_lo - 5, k.y_hi + 5).astype(I64)
    ref = np.cumsum(rng.integers(-20, 21, (n, 2)), axis=0).astype(I64)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    p = subprocess.run([sys.executable, "-c", PURE_HALF], input=json.dumps(
        [y.tolist(), ref.tolist()]), env=env, capture_output=True, text=True, check=True)
    pure = json.loads(p.stdout)
    st = mimo_init(k)
    out = np.zeros((n, 2), I64)
    mimo_run(st, np.ascontiguousarray(y), np.ascontiguousarray(ref), k, out)
    assert out.tolist() == pure["out"] and np.any(out != 0)
    assert st.s.tolist() == pure["s"] and st.eta.tolist() == pure["eta"]
    assert st.diag.tolist() == pure["diag"]
