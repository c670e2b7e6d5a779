"""Fixed-point primitives of the firmware: the only arithmetic its step function uses.

Integers are two's complement. Storage is int32 (states, coefficients) and int16 (sensor
counts, force command); products and sums are formed in int64 accumulators. Under numba
the values are machine int64; in the pure-Python path (``NUMBA_DISABLE_JIT=1``) they are
Python ints, and the checks below then catch any result that would not fit its declared
word length, which is how the tests prove the absence of overflow.
"""

from __future__ import annotations

from plant_sim.jit import jit

INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1
COUNTER_MAX = (1 << 32) - 1
"""Where the firmware's internal counters stop (ticks since reset, diagnostic and state
machine counts): ``UINT32_MAX``, their C type's largest value. They saturate there instead
of wrapping: a wrapped tick count (after 4.97 days at 10 kHz) would re-enter the warm-up,
a wrapped window count would re-arm a detection. What goes on the wire keeps the DBC's own
rule (a 12- or 8-bit count that wraps), taken from the saturated count."""


@jit
def sat(x: int, lo: int, hi: int) -> int:
    """Clamp ``x`` to ``[lo, hi]``.

    Scaling and overflow
    --------------------
    Format-agnostic: ``x``, ``lo`` and ``hi`` share one scaling. No rounding. Saturates at
    both bounds; the result has the word length of the bounds.
    """
    if x > hi:
        return hi
    if x < lo:
        return lo
    return x


@jit
def sat32(x: int) -> int:
    """Saturate an int64 value to int32.

    Scaling and overflow
    --------------------
    Keeps the scaling of ``x``. No rounding. Saturates to ``[-2^31, 2^31 - 1]``; the range
    analysis proves the firmware's stores never reach these bounds, and the firmware counts
    it if one does.
    """
    return sat(x, INT32_MIN, INT32_MAX)


@jit
def mac(acc: int, a: int, b: int) -> int:
    """Multiply-accumulate ``acc + a*b`` in int64.

    Scaling and overflow
    --------------------
    ``a`` is an int32 coefficient with ``qa`` fractional bits, ``b`` an int32 operand with
    ``qb``; the product and ``acc`` have ``qa + qb``. Exact (no rounding). The operands must
    fit int32 and the result int64: the offline range analysis bounds every accumulator
    below ``2^62``; in the pure-Python path a violation raises :class:`OverflowError`.
    """
    if a > INT32_MAX or a < INT32_MIN or b > INT32_MAX or b < INT32_MIN:
        raise OverflowError("mac operand exceeds int32")
    r = acc + a * b
    if r > INT64_MAX or r < INT64_MIN:
        raise OverflowError("mac accumulator exceeds int64")
    return r


@jit
def rshift_round(x: int, sh: int) -> int:
    """Arithmetic right shift by ``sh`` bits, rounding to nearest, ties towards +inf.

    Scaling and overflow
    --------------------
    Removes ``sh`` fractional bits: an int64 value with ``q`` fractional bits becomes one
    with ``q - sh``. Rounding adds ``2^(sh-1)`` before the shift (the usual DSP
    round-half-up); the error is within ``[-1/2, +1/2)`` LSB of the result. ``x`` must be
    below ``2^63 - 2^(sh-1)`` (guaranteed by the accumulator bound); ``sh = 0`` returns
    ``x`` unchanged.
    """
    if sh <= 0:
        return x
    r = x + (1 << (sh - 1))
    if r > INT64_MAX:
        raise OverflowError("rounding offset exceeds int64")
    return r >> sh


@jit
def scale_pow2(x: int, sh: int) -> int:
    """``x * 2^sh`` in int64: the left shift of a value that may be negative, without the
    undefined behaviour of ``x << sh`` on a negative ``x`` in C.

    Scaling and overflow
    --------------------
    Adds ``sh`` fractional bits (``0 <= sh <= 62``): a value with ``q`` fractional bits
    becomes one with ``q + sh``. Exact (no rounding). ``|x|`` must be below
    ``2^(63 - sh)``; the caller saturates ``x`` to such a bound first, and in the
    pure-Python path a product outside int64 raises :class:`OverflowError`.
    """
    r = x * (1 << sh)
    if r > INT64_MAX or r < INT64_MIN:
        raise OverflowError("scale_pow2 result exceeds int64")
    return r


@jit
def count_up(n: int) -> int:
    """A counter's next value, saturating at :data:`COUNTER_MAX`.

    Scaling and overflow
    --------------------
    Counts, no scaling. ``0 <= n <= COUNTER_MAX``; the result stays there (uint32 in C,
    where ``n + 1`` is only formed below the maximum, so it cannot wrap).
    """
    return n + 1 if n < COUNTER_MAX else COUNTER_MAX


@jit
def count_add(n: int, m: int) -> int:
    """``n + m`` for a counter, saturating at :data:`COUNTER_MAX`.

    Scaling and overflow
    --------------------
    Counts, no scaling. ``0 <= n, m <= COUNTER_MAX``; the sum is formed only when it stays
    at or below the maximum (``m <= COUNTER_MAX - n``), so it cannot wrap in uint32.
    """
    return n + m if m <= COUNTER_MAX - n else COUNTER_MAX


@jit
def div_round(num: int, den: int) -> int:
    """Integer division rounded to nearest, ties away from zero; ``den != 0``.

    Scaling and overflow
    --------------------
    The quotient's scaling is the numerator's minus the denominator's. Both are int64; the
    quotient's magnitude never exceeds the numerator's for ``|den| >= 1``, so it cannot
    overflow. Used once per reset, for the bumpless preset of the integrator.
    """
    if den == 0:
        raise ZeroDivisionError("div_round by zero")
    neg = (num < 0) != (den < 0)
    n = -num if num < 0 else num
    d = -den if den < 0 else den
    q = (n + d // 2) // d
    return -q if neg else q


WEIGHT_BITS = 15
"""Fractional bits of an interpolation weight: ``2^15`` is the whole interval."""
SPAN_MAX = 1 << 62
"""Bound on ``|hi - lo|`` for :func:`lerp` (its partial products stay within int64)."""


@jit
def interp_weight(v: int, v0: int, v1: int) -> int:
    """The weight of ``v`` between grid points ``v0 < v1``: ``floor((v - v0) 2^15 / (v1 - v0))``.

    Scaling and overflow
    --------------------
    ``v``, ``v0``, ``v1`` are uint16 counts of one scaling with ``v0 <= v <= v1`` and
    ``v0 < v1`` (the caller brackets ``v`` first); the weight has :data:`WEIGHT_BITS`
    fractional bits, from 0 at ``v0`` to ``2^15`` at ``v1``, rounded towards zero (the
    operands are non-negative). ``(v - v0) 2^15 < 2^31``: it fits uint32, and no signed
    value is shifted.
    """
    if not 0 <= v0 <= v <= v1 <= 0xFFFF or v1 <= v0:
        raise OverflowError("interp_weight operands outside 0 <= v0 <= v <= v1 <= 65535")
    return ((v - v0) << WEIGHT_BITS) // (v1 - v0)


@jit
def lerp(lo: int, hi: int, w: int) -> int:
    """``lo + (hi - lo) w / 2^15``, rounded to nearest (ties towards +inf).

    Scaling and overflow
    --------------------
    ``lo`` and ``hi`` share one scaling, which the result keeps; ``w`` has
    :data:`WEIGHT_BITS` fractional bits, ``0 <= w <= 2^15``; ``|hi - lo| < 2^62`` (checked
    when the tables are built). The product ``(hi - lo) w`` may not fit int64, so the step
    ``d = hi - lo`` is split as ``q 2^15 + r`` with ``q = floor(d / 2^15)`` (the one
    arithmetic right shift) and ``0 <= r < 2^15``: the result is
    ``lo + q w + rshift_round(r w, 15)``, equal to the exactly rounded value, with
    ``|q w| < 2^62`` and ``r w < 2^30``. The rounded step lies between 0 and ``d``, so the
    result lies between ``lo`` and ``hi``: it fits whatever type both do, is ``lo`` at
    ``w = 0`` and ``hi`` at ``w = 2^15``.
    """
    d = hi - lo
    if d >= SPAN_MAX or d <= -SPAN_MAX or w < 0 or w > (1 << WEIGHT_BITS):
        raise OverflowError("lerp operands outside |hi - lo| < 2^62, 0 <= w <= 2^15")
    q = d >> WEIGHT_BITS  # floor, also for d < 0
    r = d - q * (1 << WEIGHT_BITS)
    return lo + q * w + rshift_round(r * w, WEIGHT_BITS)
