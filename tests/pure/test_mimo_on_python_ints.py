"""Run by tests/test_mimo_step.py in a subprocess with NUMBA_DISABLE_JIT=1.

The generic step's own source as plain Python on the half car's tables, held as Python
ints (object arrays): nothing wraps, and the primitives of firmware_model.fixed raise
OverflowError on any operand or accumulator that leaves its declared word. Every
intermediate is so checked against its word, for sensor counts and set points anywhere in
their ranges and at their ends, entered at any point of the warm-up or of RUN.
"""

import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.controller import Diag
from firmware_model.half_counts import half_fixed_point
from firmware_model.half_design import design_half
from firmware_model.half_loop import half_realise
from firmware_model.mimo_step import MimoTables, mimo_init, mimo_step, mimo_tables

assert os.environ.get("NUMBA_DISABLE_JIT") == "1", "run through tests/test_mimo_step.py"

_D = design_half()
_FP = half_fixed_point(_D, half_realise(_D))
WARMUP = 200
REF_MAX = int(_FP.float_ctrl.ref_max)


def _python_int_tables():
    k = mimo_tables(_FP.fields, warmup=WARMUP, delay=1)
    k = MimoTables(**{name: (np.array(v.tolist(), dtype=object) if isinstance(v, np.ndarray)
                             else int(v)) for name, v in k._asdict().items()})
    st_ = mimo_init(mimo_tables(_FP.fields, warmup=WARMUP, delay=1))
    st_ = type(st_)(*(np.zeros(a.shape, dtype=object) for a in st_))
    for a in st_:
        a[...] = 0
    return st_, k


K = mimo_tables(_FP.fields, warmup=WARMUP, delay=1)
LO, HI = [int(v) for v in K.y_lo], [int(v) for v in K.y_hi]
sensor = st.tuples(*(st.one_of(st.integers(lo, hi), st.sampled_from([lo, hi, lo - 7, hi + 7]))
                     for lo, hi in zip(LO, HI, strict=True)))
ref = st.tuples(*(st.sampled_from([-REF_MAX, 0, REF_MAX]) for _ in range(2)))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=st.lists(st.tuples(sensor, ref), min_size=1, max_size=30),
       repeat=st.integers(1, 300), start=st.integers(0, WARMUP + 50))
def test_no_intermediate_leaves_its_word(seq, repeat, start):
    state, k = _python_int_tables()
    state.ticks[0] = start
    u = np.zeros(2, dtype=object)
    for y, r in seq:
        y_arr, r_arr = np.array(y, dtype=object), np.array(r, dtype=object)
        for _ in range(repeat):
            mimo_step(state, y_arr, r_arr, k, u)
            assert all(-k.u_lim <= v <= k.u_lim for v in u)
    assert all(-(2**31) <= v < 2**31 for v in state.s)
    assert all(-(2**63) <= v < 2**63 for v in state.eta)
    assert state.diag[Diag.STORE_SATURATIONS] == 0
