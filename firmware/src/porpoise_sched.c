/*
 * The speed schedule (porpoise_sched.h): C port of firmware_model/schedule_cal.py, bit for
 * bit (tests/test_c_schedule.py). Its arithmetic is unsigned throughout: spans of int64
 * fields and the interpolation's division by the grid interval (lerp_counts), in 32-bit
 * divisions (divmod_u16).
 */
#include "porpoise_sched.h"

#include <stddef.h>

#define SPAN_LIMIT ((uint64_t)1u << 62) /* firmware_model.fixed.SPAN_MAX */

/*
 * |hi - lo|, exact for any two int64 values.
 *
 * Scaling and overflow: the difference of the bit patterns in uint64 (defined modulo
 * 2^64); the true difference lies in 0..2^64 - 1, so the result is exact. No signed
 * arithmetic.
 */
static uint64_t span(int64_t lo, int64_t hi)
{
    uint64_t r;
    if (hi >= lo) {
        r = (uint64_t)hi - (uint64_t)lo;
    } else {
        r = (uint64_t)lo - (uint64_t)hi;
    }
    return r;
}

/*
 * 1 when every scheduled field steps by less than 2^62 from lo to hi (porpoise_lerp's
 * domain), else 0.
 *
 * Scaling and overflow: see span.
 */
static int32_t spans_ok(const porpoise_cal_t *lo, const porpoise_cal_t *hi)
{
    uint64_t worst = span(lo->ki, hi->ki);
    uint32_t i;
    uint32_t j;
    uint64_t s;
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        s = span(lo->ks[i], hi->ks[i]);
        worst = (s > worst) ? s : worst;
        s = span(lo->ce[i], hi->ce[i]);
        worst = (s > worst) ? s : worst;
        s = span(lo->bias[i], hi->bias[i]);
        worst = (s > worst) ? s : worst;
        for (j = 0u; j < PORPOISE_N_STATES; j++) {
            s = span(lo->a[i][j], hi->a[i][j]);
            worst = (s > worst) ? s : worst;
        }
        for (j = 0u; j < PORPOISE_N_INPUTS; j++) {
            s = span(lo->b[i][j], hi->b[i][j]);
            worst = (s > worst) ? s : worst;
        }
    }
    s = span(lo->u0, hi->u0);
    worst = (s > worst) ? s : worst;
    s = span(lo->e0, hi->e0);
    worst = (s > worst) ? s : worst;
    return (worst < SPAN_LIMIT) ? 1 : 0;
}

/*
 * 1 when p carries the same identity, formats and limits as first (every field that does
 * not change with speed), else 0.
 *
 * Scaling and overflow: comparisons only.
 */
static int32_t same_fixed_part(const porpoise_cal_t *first, const porpoise_cal_t *p)
{
    int32_t same = 1;
    uint32_t i;
    if ((p->format != first->format) || (p->hash32 != first->hash32)
        || (p->warmup != first->warmup) || (p->delay != first->delay)
        || (p->eta_extra != first->eta_extra) || (p->sh_u != first->sh_u)
        || (p->sh_e != first->sh_e) || (p->u_lim != first->u_lim)
        || (p->acc_max != first->acc_max) || (p->pot_max != first->pot_max)
        || (p->eta_max != first->eta_max)) {
        same = 0;
    }
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        if (p->sh_x[i] != first->sh_x[i]) {
            same = 0;
        }
    }
    return same;
}

/*
 * PORPOISE_OK when T may be interpolated: 2..PORPOISE_SCHED_MAX_POINTS tables, each
 * passing porpoise_cal_check, at strictly increasing speeds, sharing every field that does
 * not change with speed, each scheduled field stepping by less than 2^62 between
 * neighbours; PORPOISE_E_SCHED otherwise (or the first table's own refusal).
 *
 * Scaling and overflow: see porpoise_cal_check, spans_ok.
 */
porpoise_status_t porpoise_sched_check(const porpoise_sched_t *T)
{
    porpoise_status_t st = PORPOISE_OK;
    uint32_t i;
    if ((T == NULL) || (T->speed == NULL) || (T->point == NULL)) {
        st = PORPOISE_E_NULL;
    } else if ((T->n < 2u) || (T->n > PORPOISE_SCHED_MAX_POINTS)) {
        st = PORPOISE_E_SCHED;
    } else {
        for (i = 0u; i < T->n; i++) {
            if (st == PORPOISE_OK) {
                st = porpoise_cal_check(&T->point[i]);
            }
        }
        for (i = 1u; i < T->n; i++) {
            if ((st == PORPOISE_OK)
                && ((T->speed[i] <= T->speed[i - 1u])
                    || (same_fixed_part(&T->point[0], &T->point[i]) == 0)
                    || (spans_ok(&T->point[i - 1u], &T->point[i]) == 0))) {
                st = PORPOISE_E_SCHED;
            }
        }
    }
    return st;
}

/*
 * m / den into the return value and m % den into *rem, for 1 <= den <= 65535, by 32-bit
 * divisions only (a 64-bit division is a library call on a 32-bit core; the M4's UDIV
 * takes 32 bits).
 *
 * Scaling and overflow: unsigned throughout. m is taken in four 16-bit digits from the
 * top; each partial dividend is r 2^16 + digit with the running remainder r < den < 2^16,
 * so it is below 2^32 and its quotient digit below 2^16; the quotient, shifted in 16 bits
 * at a time, is m / den exactly.
 */
static uint64_t divmod_u16(uint64_t m, uint32_t den, uint32_t *rem)
{
    uint64_t q = 0u;
    uint32_t r = 0u;
    uint32_t k;
    for (k = 0u; k < 4u; k++) {
        uint32_t at = 48u - (16u * k);
        uint64_t top = (m >> at) & 0xFFFFu;
        uint32_t part = (r << 16u) | (uint32_t)top;
        uint32_t digit = part / den;
        q = (q << 16u) | (uint64_t)digit;
        r = part % den;
    }
    *rem = r;
    return q;
}

/*
 * lo + (hi - lo) num / den, rounded to nearest (ties away from lo): the table's field at
 * the exact weight num / den of the speed in its interval (firmware_model.schedule_cal.
 * lerp_counts).
 *
 * Scaling and overflow: lo and hi share one scaling, which the result keeps;
 * 0 <= num <= den, 1 <= den <= 65535 (porpoise_sched_at brackets the speed);
 * |hi - lo| < 2^62 (porpoise_sched_check). The step's magnitude m = span(lo, hi) is split
 * as q den + r (divmod_u16, 0 <= r < den): the rounded step is
 * q num + (r num + floor(den / 2)) / den, the exactly rounded m num / den, with
 * q num <= m < 2^62 (uint64) and r num + floor(den / 2) <= 65534 * 65535 + 32767 < 2^32
 * (uint32). It lies between 0 and m, so the result lies between lo and hi: it fits
 * whatever type both do.
 */
static int64_t lerp_counts(int64_t lo, int64_t hi, uint32_t num, uint32_t den)
{
    uint32_t r;
    uint64_t q = divmod_u16(span(lo, hi), den, &r);
    uint32_t tail = ((r * num) + (den / 2u)) / den;
    uint64_t step = (q * (uint64_t)num) + (uint64_t)tail;
    int64_t out;
    if (hi >= lo) {
        out = lo + (int64_t)step;
    } else {
        out = lo - (int64_t)step;
    }
    return out;
}

/*
 * One int32 coefficient between lo and hi at weight num / den.
 *
 * Scaling and overflow: lerp_counts's result lies between lo and hi, so it fits int32
 * and the narrowing conversion is exact.
 */
static int32_t lerp32(int32_t lo, int32_t hi, uint32_t num, uint32_t den)
{
    return (int32_t)lerp_counts((int64_t)lo, (int64_t)hi, num, den);
}

/*
 * out = lo with every scheduled field interpolated towards hi at weight num / den.
 *
 * Scaling and overflow: each field keeps its format (the same in lo and hi); see
 * lerp_counts and lerp32.
 */
static void lerp_table(const porpoise_cal_t *lo, const porpoise_cal_t *hi, uint32_t num,
                       uint32_t den, porpoise_cal_t *out)
{
    uint32_t i;
    uint32_t j;
    *out = *lo;
    out->ki = lerp32(lo->ki, hi->ki, num, den);
    out->u0 = lerp_counts(lo->u0, hi->u0, num, den);
    out->e0 = lerp_counts(lo->e0, hi->e0, num, den);
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        out->ks[i] = lerp32(lo->ks[i], hi->ks[i], num, den);
        out->ce[i] = lerp32(lo->ce[i], hi->ce[i], num, den);
        out->bias[i] = lerp_counts(lo->bias[i], hi->bias[i], num, den);
        for (j = 0u; j < PORPOISE_N_STATES; j++) {
            out->a[i][j] = lerp32(lo->a[i][j], hi->a[i][j], num, den);
        }
        for (j = 0u; j < PORPOISE_N_INPUTS; j++) {
            out->b[i][j] = lerp32(lo->b[i][j], hi->b[i][j], num, den);
        }
    }
}

/*
 * The table at `speed` [counts] into out, for a T that passed porpoise_sched_check: the
 * grid interval around speed (held at the ends: the first table at or below the first
 * speed, the last at or above the last), its exact weight (speed - v0) / (v1 - v0), every
 * scheduled field interpolated, and out's crc32 recomputed. Equal to
 * firmware_model.schedule_cal.coefficients_at. A NULL T or out changes nothing.
 *
 * Scaling and overflow: speeds are uint16 counts; the weight's numerator and denominator
 * are differences of increasing counts, 0 <= num <= den <= 65535 and den >= 1 (unsigned);
 * the fields as lerp_table. The bracket search stops at the last interval:
 * speed < T->speed[n - 1] there.
 */
void porpoise_sched_at(const porpoise_sched_t *T, uint16_t speed, porpoise_cal_t *out)
{
    if ((T != NULL) && (out != NULL)) {
        uint32_t last = T->n - 1u;
        uint32_t i = 0u;
        uint32_t num = 0u;
        uint32_t den = 1u;
        if (speed <= T->speed[0]) {
            num = 0u;
        } else if (speed >= T->speed[last]) {
            i = last - 1u;
            num = 1u;
        } else {
            while (T->speed[i + 1u] <= speed) {
                i++;
            }
            num = (uint32_t)speed - (uint32_t)T->speed[i];
            den = (uint32_t)T->speed[i + 1u] - (uint32_t)T->speed[i];
        }
        lerp_table(&T->point[i], &T->point[i + 1u], num, den, out);
        out->crc32 = porpoise_cal_crc32(out);
    }
}
