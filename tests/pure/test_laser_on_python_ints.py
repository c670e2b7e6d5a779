"""Run by tests/test_laser_fixed.py in a subprocess with NUMBA_DISABLE_JIT=1: the laser
firmware on Python ints, every intermediate checked against its word (as
test_firmware_on_python_ints.py does for the two-sensor step)."""

import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_model.controller import Diag, fw_init
from firmware_model.laser_fixed import COUNT_MAX, fw_step_laser, laser_fw_init
from tests.laser_tables import laser_tables

assert os.environ.get("NUMBA_DISABLE_JIT") == "1", "run through tests/test_laser_fixed.py"

_, CAL, _, LK = laser_tables()


def _objects(t):
    return type(t)(**{n: (np.array(v.tolist(), dtype=object) if isinstance(v, np.ndarray)
                          else v) for n, v in t._asdict().items()})


def _tables():
    state, k = fw_init(CAL)
    state = type(state)(*(np.zeros(a.shape, dtype=object) for a in state))
    ls = type(laser_fw_init())(*(np.zeros(a.shape, dtype=object) for a in laser_fw_init()))
    for a in (*state, *ls):
        a[...] = 0
    return state, _objects(k), ls, _objects(LK)


reading = st.tuples(st.integers(-CAL.acc_max, CAL.acc_max), st.integers(0, CAL.pot_max),
                    st.one_of(st.integers(0, COUNT_MAX), st.sampled_from([0, COUNT_MAX,
                                                                          LK.c0 >> 12])),
                    st.booleans(), st.booleans())


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seq=st.lists(reading, min_size=1, max_size=40), repeat=st.integers(1, 300),
       start=st.integers(0, 12_000))
def test_no_intermediate_leaves_its_word(seq, repeat, start):
    state, k, ls, lk = _tables()
    state.ticks[0] = start
    for acc, pot, count, fresh, valid in seq:
        for _ in range(repeat):
            u = fw_step_laser(state, ls, acc, pot, count, fresh, valid, k, lk)
            assert -CAL.u_lim <= u <= CAL.u_lim
    assert all(-(2**31) <= v < 2**31 for v in state.s)
    assert all(-(2**31) <= v < 2**31 for v in ls.pred)
    assert state.diag[Diag.STORE_SATURATIONS] == 0
