"""The C primitives (firmware/include/porpoise_fixed.h) equal firmware_model/fixed.py's,
bit for bit, over their whole documented domains and densely at every boundary."""

from enum import IntEnum

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware.binding import library
from firmware_model.fixed import (
    COUNTER_MAX,
    INT32_MAX,
    INT32_MIN,
    INT64_MAX,
    INT64_MIN,
    SPAN_MAX,
    WEIGHT_BITS,
    count_add,
    count_up,
    div_round,
    interp_weight,
    lerp,
    mac,
    rshift_round,
    sat,
    sat32,
    scale_pow2,
)

PURE = {f.__name__: f.py_func for f in (div_round, mac, rshift_round, sat, sat32, scale_pow2,
                                        count_up, count_add, interp_weight, lerp)}


class Op(IntEnum):
    """``porpoise_sil_fixed``'s operations."""

    ASR64 = 0
    SAT = 1
    SAT32 = 2
    MAC = 3
    RSHIFT_ROUND = 4
    DIV_ROUND = 5
    SCALE_POW2 = 6
    COUNT_UP = 7
    COUNT_ADD = 8
    INTERP_WEIGHT = 9
    LERP = 10


def c(op: Op, x: int, y: int = 0, z: int = 0) -> int:
    return int(library().porpoise_sil_fixed(op, x, y, z))


def _edges(*centres: int, span: int = 2) -> list[int]:
    return sorted({v + d for v in centres for d in range(-span, span + 1)})


I64_EDGES = [v for v in _edges(0, INT32_MIN, INT32_MAX, 1 << 40, -(1 << 40), INT64_MIN + 2,
                               INT64_MAX - 2) if INT64_MIN <= v <= INT64_MAX]


@pytest.mark.parametrize("x", I64_EDGES)
@pytest.mark.parametrize("sh", [0, 1, 2, 30, 31, 62, 63])
def test_asr64_is_floor_division_by_a_power_of_two(x, sh):
    assert c(Op.ASR64, x, sh) == x >> sh  # Python's >> is floor division on any int


@given(x=st.integers(INT64_MIN, INT64_MAX), sh=st.integers(0, 63))
def test_asr64_for_any_int64(x, sh):
    assert c(Op.ASR64, x, sh) == x >> sh


@pytest.mark.parametrize("x", I64_EDGES)
def test_sat32_at_its_edges(x):
    assert c(Op.SAT32, x) == sat32(x) == PURE["sat32"](x)


@given(x=st.integers(INT64_MIN, INT64_MAX), lo=st.integers(-(1 << 40), 0),
       hi=st.integers(0, 1 << 40))
def test_sat(x, lo, hi):
    assert c(Op.SAT, x, lo, hi) == PURE["sat"](x, lo, hi)


@pytest.mark.parametrize("a", _edges(INT32_MIN + 2, INT32_MAX - 2, 0))
@pytest.mark.parametrize("b", [INT32_MIN, -1, 0, 1, INT32_MAX])
def test_mac_at_the_operand_edges(a, b):
    acc = 1 << 61
    assert c(Op.MAC, acc, a, b) == PURE["mac"](acc, a, b)


@given(acc=st.integers(-(1 << 61), 1 << 61), a=st.integers(INT32_MIN, INT32_MAX),
       b=st.integers(INT32_MIN, INT32_MAX))
def test_mac(acc, a, b):
    assert c(Op.MAC, acc, a, b) == PURE["mac"](acc, a, b)


@pytest.mark.parametrize("x", [v for v in I64_EDGES if v < INT64_MAX - (1 << 41)])
@pytest.mark.parametrize("sh", [0, 1, 14, 23, 26, 30, 42])
def test_rshift_round_at_the_edges(x, sh):
    assert c(Op.RSHIFT_ROUND, x, sh) == PURE["rshift_round"](x, sh)


@given(x=st.integers(INT64_MIN, INT64_MAX - (1 << 61)), sh=st.integers(0, 62))
def test_rshift_round(x, sh):
    assert c(Op.RSHIFT_ROUND, x, sh) == PURE["rshift_round"](x, sh)


@pytest.mark.parametrize("num", _edges(0, 7, -7, INT64_MAX - 2, INT64_MIN + 3))
@pytest.mark.parametrize("den", [1, -1, 2, -2, 3, INT32_MAX, INT32_MIN, INT64_MAX])
def test_div_round_at_the_edges(num, den):
    assert c(Op.DIV_ROUND, num, den) == PURE["div_round"](num, den)


@given(num=st.integers(INT64_MIN + 1, INT64_MAX),
       den=st.integers(INT64_MIN + 1, INT64_MAX).filter(bool))
def test_div_round(num, den):
    assert c(Op.DIV_ROUND, num, den) == PURE["div_round"](num, den)


@given(data=st.data(), sh=st.integers(0, 62))
def test_scale_pow2_within_its_domain(data, sh):
    bound = (1 << (63 - sh)) - 1
    x = data.draw(st.integers(-bound, bound) | st.sampled_from([-bound, bound, 0, 1, -1]))
    assert c(Op.SCALE_POW2, x, sh) == PURE["scale_pow2"](x, sh) == x << sh


@pytest.mark.parametrize("n", [v for v in _edges(2, COUNTER_MAX - 2) if 0 <= v <= COUNTER_MAX])
def test_count_up(n):
    assert c(Op.COUNT_UP, n) == PURE["count_up"](n) == min(n + 1, COUNTER_MAX)


@given(n=st.integers(0, COUNTER_MAX), m=st.integers(0, COUNTER_MAX))
def test_count_add(n, m):
    assert c(Op.COUNT_ADD, n, m) == PURE["count_add"](n, m)


@pytest.mark.parametrize(("n", "m"), [(COUNTER_MAX, 1), (COUNTER_MAX - 1, 1), (1, COUNTER_MAX),
                                      (COUNTER_MAX, COUNTER_MAX), (0, 0), (COUNTER_MAX - 7, 7),
                                      (COUNTER_MAX - 7, 8)])
def test_count_add_at_the_maximum(n, m):
    assert c(Op.COUNT_ADD, n, m) == PURE["count_add"](n, m)


WHOLE = 1 << WEIGHT_BITS
SPAN_EDGES = [d for d in _edges(0, SPAN_MAX - 3, -(SPAN_MAX - 3), 1 << 31, -(1 << 31),
                                 1 << 47, -(1 << 47))
              if -SPAN_MAX < d < SPAN_MAX]


@pytest.mark.parametrize(("v", "v0", "v1"), [(0, 0, 1), (1, 0, 1), (0, 0, 0xFFFF),
                                             (0xFFFF, 0, 0xFFFF), (0xFFFE, 0, 0xFFFF),
                                             (1, 0, 0xFFFF), (0xFFFF, 0xFFFE, 0xFFFF),
                                             (5000, 5000, 10000), (9999, 5000, 10000)])
def test_interp_weight_at_the_edges(v, v0, v1):
    w = c(Op.INTERP_WEIGHT, v, v0, v1)
    assert w == PURE["interp_weight"](v, v0, v1) == ((v - v0) * WHOLE) // (v1 - v0)
    assert (v != v0 or w == 0) and (w == WHOLE) == (v == v1)


@given(data=st.data())
def test_interp_weight(data):
    v0 = data.draw(st.integers(0, 0xFFFE))
    v1 = data.draw(st.integers(v0 + 1, 0xFFFF))
    v = data.draw(st.integers(v0, v1))
    assert c(Op.INTERP_WEIGHT, v, v0, v1) == PURE["interp_weight"](v, v0, v1)


@pytest.mark.parametrize("v", [-1, 0x10000])
def test_interp_weight_refuses_what_is_not_bracketed(v):
    with pytest.raises(OverflowError):
        PURE["interp_weight"](v, 0, 100)
    with pytest.raises(OverflowError):
        PURE["interp_weight"](50, 60, 60)


@pytest.mark.parametrize("d", SPAN_EDGES)
@pytest.mark.parametrize("w", [0, 1, WHOLE // 2 - 1, WHOLE // 2, WHOLE - 1, WHOLE])
@pytest.mark.parametrize("lo", [INT64_MIN + SPAN_MAX, -1, 0, INT32_MAX, INT64_MAX - SPAN_MAX])
def test_lerp_at_the_edges(lo, d, w):
    hi = lo + d
    r = c(Op.LERP, lo, hi, w)
    assert r == PURE["lerp"](lo, hi, w) and min(lo, hi) <= r <= max(lo, hi)
    assert (w != 0 or r == lo) and (w != WHOLE or r == hi)


@given(lo=st.integers(INT32_MIN, INT32_MAX), hi=st.integers(INT32_MIN, INT32_MAX),
       w=st.integers(0, WHOLE))
def test_lerp_of_int32_stays_between_and_rounds_to_nearest(lo, hi, w):
    r = c(Op.LERP, lo, hi, w)
    assert r == PURE["lerp"](lo, hi, w) and min(lo, hi) <= r <= max(lo, hi)
    exact = lo * WHOLE + (hi - lo) * w  # the value times 2^15
    assert -WHOLE // 2 < r * WHOLE - exact <= WHOLE // 2  # ties round up


@given(data=st.data(), w=st.integers(0, WHOLE))
def test_lerp_of_int64_is_the_exactly_rounded_value(data, w):
    lo = data.draw(st.integers(INT64_MIN + SPAN_MAX, INT64_MAX - SPAN_MAX))
    hi = lo + data.draw(st.integers(-SPAN_MAX + 1, SPAN_MAX - 1))
    r = c(Op.LERP, lo, hi, w)
    assert r == PURE["lerp"](lo, hi, w) == (lo * WHOLE + (hi - lo) * w + WHOLE // 2) // WHOLE
    assert min(lo, hi) <= r <= max(lo, hi)


@pytest.mark.parametrize("d", [SPAN_MAX, -SPAN_MAX])
def test_lerp_refuses_a_span_beyond_its_bound(d):
    with pytest.raises(OverflowError):
        PURE["lerp"](0, d, 1)
