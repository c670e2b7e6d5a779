/*
 * Fixed-point primitives of the firmware: the only arithmetic the step uses.
 * C port of firmware_model/fixed.py, bit for bit (tests/test_c_fixed.py).
 *
 * Integers are two's complement (the exact-width types of <stdint.h> are, C99 7.18.1.1).
 * Storage is int32 (states, coefficients) and int16 (sensor counts, force command);
 * products and sums are formed in int64 accumulators. The offline range analysis
 * (firmware_model/ranges.py, checks.py) proves that no accumulator of the step leaves
 * int64 for any input sequence, so no signed overflow (undefined behaviour) can occur;
 * the sanitizer build of the SIL driver checks it on every test sequence.
 *
 * Every signed right shift goes through porpoise_asr64, which is defined for negative
 * values too; no negative value is ever shifted left (porpoise_scale_pow2 multiplies).
 */
#ifndef PORPOISE_FIXED_H
#define PORPOISE_FIXED_H

#include <stdint.h>

/* Where the internal counters stop (firmware_model.fixed.COUNTER_MAX). */
#define PORPOISE_COUNTER_MAX UINT32_MAX

/*
 * Arithmetic right shift: floor(x / 2^sh).
 *
 * Scaling and overflow: removes sh fractional bits (0 <= sh <= 63), rounding towards
 * minus infinity. C99 6.5.7 leaves the right shift of a negative value implementation-
 * defined, so no signed value is shifted at all: x >= 0 is shifted as the uint64 of the
 * same value; for x < 0, ~x as uint64 is -x - 1 (below 2^63), and
 * floor(x / 2^sh) = -((-x - 1) >> sh) - 1, formed in int64 from a value below 2^63, so
 * nothing overflows. The one arithmetic right shift of the firmware: every signed shift
 * goes through it.
 */
static inline int64_t porpoise_asr64(int64_t x, uint32_t sh)
{
    int64_t r;
    uint64_t u;
    if (x >= 0) {
        u = (uint64_t)x;
        u >>= sh;
        r = (int64_t)u;
    } else {
        u = ~(uint64_t)x;
        u >>= sh;
        r = -(int64_t)u - 1;
    }
    return r;
}

/*
 * Clamp x to [lo, hi] (lo <= hi).
 *
 * Scaling and overflow: format-agnostic, x, lo and hi share one scaling; no rounding,
 * no arithmetic, so no overflow.
 */
static inline int64_t porpoise_sat(int64_t x, int64_t lo, int64_t hi)
{
    int64_t r = x;
    if (x > hi) {
        r = hi;
    } else if (x < lo) {
        r = lo;
    } else {
        /* within range */
    }
    return r;
}

/*
 * Saturate an int64 value to int32.
 *
 * Scaling and overflow: keeps the scaling of x; no rounding. The result is within
 * [INT32_MIN, INT32_MAX] by construction, so the narrowing conversion is exact.
 */
static inline int32_t porpoise_sat32(int64_t x)
{
    return (int32_t)porpoise_sat(x, (int64_t)INT32_MIN, (int64_t)INT32_MAX);
}

/*
 * Multiply-accumulate acc + a*b in int64.
 *
 * Scaling and overflow: a has qa fractional bits, b has qb, the product and acc qa + qb.
 * The product of two int32 values always fits int64 (|a*b| <= 2^62); the sum must stay
 * in int64, which the range analysis proves for every accumulator of the step (bounded
 * below 2^62). Exact, no rounding.
 */
static inline int64_t porpoise_mac(int64_t acc, int32_t a, int32_t b)
{
    return acc + ((int64_t)a * (int64_t)b);
}

/*
 * Arithmetic right shift by sh bits, rounding to nearest, ties towards +infinity.
 *
 * Scaling and overflow: removes sh fractional bits (0 <= sh <= 62). Adds 2^(sh-1) before
 * the shift (round half up): the error is within [-1/2, +1/2) LSB of the result. x must be
 * below 2^63 - 2^(sh-1), which the accumulator bounds guarantee; sh = 0 returns x.
 */
static inline int64_t porpoise_rshift_round(int64_t x, uint32_t sh)
{
    int64_t r = x;
    if (sh > 0u) {
        uint32_t below = sh - 1u;
        uint64_t half = (uint64_t)1u << below;
        r = porpoise_asr64(x + (int64_t)half, sh);
    }
    return r;
}

/*
 * Integer division rounded to nearest, ties away from zero; den != 0.
 *
 * Scaling and overflow: the quotient's scaling is the numerator's minus the
 * denominator's. The magnitudes are formed in uint64 (so no signed negation can
 * overflow); for num > INT64_MIN and den != 0 the quotient's magnitude is at most the
 * numerator's, so it fits int64 again. n + d/2 < 2^64 since n <= 2^63 and d/2 <= 2^62.
 * Used once per reset, for the bumpless preset of the integrator (den = ki, which the
 * calibration check proves nonzero).
 */
static inline int64_t porpoise_div_round(int64_t num, int64_t den)
{
    uint64_t n = (num < 0) ? (0u - (uint64_t)num) : (uint64_t)num;
    uint64_t d = (den < 0) ? (0u - (uint64_t)den) : (uint64_t)den;
    uint64_t q = 0u;
    int64_t r;
    if (d != 0u) {
        q = (n + (d / 2u)) / d;
    }
    if (q > (uint64_t)INT64_MAX) {
        q = (uint64_t)INT64_MAX; /* only for num = INT64_MIN, outside the domain */
    }
    r = (int64_t)q;
    if ((num < 0) != (den < 0)) {
        r = -r;
    }
    return r;
}

/*
 * x * 2^sh: the left shift of a value that may be negative, without undefined behaviour.
 *
 * Scaling and overflow: adds sh fractional bits (0 <= sh <= 62); exact. |x| must be below
 * 2^(63 - sh): the caller saturates x to such a bound first (the preset saturates the
 * integrator's top word to +/-eta_max / 2^eta_extra, so the product stays within
 * +/-eta_max <= 2^62, a bound the calibration check enforces).
 */
static inline int64_t porpoise_scale_pow2(int64_t x, uint32_t sh)
{
    uint64_t scale = 1u;
    int64_t factor;
    scale <<= sh;
    factor = (int64_t)scale; /* 2^sh <= 2^62: the value converts exactly */
    return x * factor;
}

/*
 * A counter's next value, saturating at PORPOISE_COUNTER_MAX.
 *
 * Scaling and overflow: counts, no scaling; n + 1 is formed only below the maximum, so
 * the uint32 never wraps (a wrapped tick count would re-enter the warm-up).
 */
static inline uint32_t porpoise_count_up(uint32_t n)
{
    uint32_t r = PORPOISE_COUNTER_MAX;
    if (n < PORPOISE_COUNTER_MAX) {
        r = n + 1u;
    }
    return r;
}

/*
 * n + m for a counter, saturating at PORPOISE_COUNTER_MAX.
 *
 * Scaling and overflow: counts, no scaling; the sum is formed only when
 * m <= PORPOISE_COUNTER_MAX - n, so the uint32 never wraps.
 */
static inline uint32_t porpoise_count_add(uint32_t n, uint32_t m)
{
    uint32_t r = PORPOISE_COUNTER_MAX;
    if (m <= (PORPOISE_COUNTER_MAX - n)) {
        r = n + m;
    }
    return r;
}

/* Fractional bits of an interpolation weight (firmware_model.fixed.WEIGHT_BITS). */
#define PORPOISE_WEIGHT_BITS 15u
#define PORPOISE_WEIGHT_ONE 32768u /* 2^PORPOISE_WEIGHT_BITS: the whole interval */

/*
 * The weight of v between grid points v0 < v1: floor((v - v0) 2^15 / (v1 - v0)).
 *
 * Scaling and overflow: v, v0, v1 are uint16 counts of one scaling with v0 <= v <= v1
 * and v0 < v1 (the caller brackets v first); the weight has PORPOISE_WEIGHT_BITS
 * fractional bits, 0 at v0 to 2^15 at v1, rounded towards zero. (v - v0) 2^15 < 2^31 is
 * formed in uint32: unsigned operands only, nothing wraps.
 */
static inline uint32_t porpoise_interp_weight(uint16_t v, uint16_t v0, uint16_t v1)
{
    uint32_t num = ((uint32_t)v - (uint32_t)v0) << PORPOISE_WEIGHT_BITS;
    uint32_t den = (uint32_t)v1 - (uint32_t)v0;
    return num / den;
}

/*
 * lo + (hi - lo) w / 2^15, rounded to nearest (ties towards +inf).
 *
 * Scaling and overflow: lo and hi share one scaling, which the result keeps; w has
 * PORPOISE_WEIGHT_BITS fractional bits, 0 <= w <= 2^15; |hi - lo| < 2^62
 * (porpoise_sched_check enforces it for every table). The product (hi - lo) w may not fit
 * int64, so d = hi - lo is split as q 2^15 + r, q = floor(d / 2^15) by porpoise_asr64 and
 * 0 <= r < 2^15 (q 2^15 is a product, not a shift): lo + q w + rshift_round(r w, 15) is
 * the exactly rounded value, with |q w| < 2^62 and r w < 2^30. The rounded step lies
 * between 0 and d, so the result lies between lo and hi: it fits whatever type both do.
 */
static inline int64_t porpoise_lerp(int64_t lo, int64_t hi, uint32_t w)
{
    int64_t d = hi - lo;
    int64_t q = porpoise_asr64(d, PORPOISE_WEIGHT_BITS);
    int64_t r = d - (q * (int64_t)PORPOISE_WEIGHT_ONE);
    int64_t ww = (int64_t)w;
    return lo + (q * ww) + porpoise_rshift_round(r * ww, PORPOISE_WEIGHT_BITS);
}

#endif /* PORPOISE_FIXED_H */
