/*
 * The speed schedule (porpoise_sched.h): C port of firmware_model/schedule_cal.py, bit for
 * bit (tests/test_c_schedule.py). Its arithmetic is unsigned throughout: spans of int64
 * fields and the interpolation's division by the grid interval, in 32-bit divisions only
 * (lerp_counts through divmod_u16 for the int64 fields, lerp32 in one for the int32 ones).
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
 * 1 when every scheduled field steps by less than 2^62 from lo to hi (lerp_counts's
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
 * 0 <= num <= den, 1 <= den <= 65535 (bracket); |hi - lo| < 2^62 (porpoise_sched_check).
 * The step's magnitude m = span(lo, hi) is split as q den + r (divmod_u16, 0 <= r < den):
 * the rounded step is q num + (r num + floor(den / 2)) / den, the exactly rounded
 * m num / den, with q num <= m < 2^62 (uint64) and
 * r num + floor(den / 2) <= 65534 * 65535 + 32767 < 2^32 (uint32). It lies between 0 and
 * m, so the result lies between lo and hi: it fits whatever type both do.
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
 * One int32 coefficient between lo and hi at weight num / den: lerp_counts's value, in
 * 32-bit arithmetic (41 of a table's 47 scheduled fields are int32; with lerp_counts's four
 * 16-bit digits for them a SensorData frame with its fill slice went over its instruction
 * budget: docs/firmware.md).
 *
 * Scaling and overflow: unsigned, then one widening. m = |hi - lo| < 2^32 is the difference
 * of the bit patterns modulo 2^32, exact since the true difference lies in 0..2^32 - 1; it is
 * split as q den + r by one 32-bit division (1 <= den <= 65535, 0 <= r < den); the rounded
 * step q num + (r num + floor(den / 2)) / den is lerp_counts's exactly rounded m num / den,
 * with q num <= m (num <= den) and r num + floor(den / 2) < 2^32 as in lerp_counts, and it is
 * at most m, so both sums fit uint32 and the result lies between lo and hi: lo plus or minus
 * the step in int64 fits int32 and the narrowing conversion is exact.
 */
static int32_t lerp32(int32_t lo, int32_t hi, uint32_t num, uint32_t den)
{
    uint32_t m;
    uint32_t step;
    int64_t out;
    if (hi >= lo) {
        m = (uint32_t)hi - (uint32_t)lo;
    } else {
        m = (uint32_t)lo - (uint32_t)hi;
    }
    step = ((m / den) * num) + ((((m % den) * num) + (den / 2u)) / den);
    if (hi >= lo) {
        out = (int64_t)lo + (int64_t)step;
    } else {
        out = (int64_t)lo - (int64_t)step;
    }
    return (int32_t)out;
}

/*
 * The scheduled fields of one part of out (PORPOISE_CAL_CRC_HEAD to PORPOISE_CAL_CRC_TAIL:
 * the fields that part of the CRC-32 covers) interpolated from lo towards hi at the exact
 * weight w.num / w.den; the other fields of out as they are. A part out of range changes
 * nothing.
 *
 * Scaling and overflow: each field keeps its format (the same in lo and hi); see
 * lerp_counts and lerp32.
 */
static void lerp_part(const porpoise_cal_t *lo, const porpoise_cal_t *hi,
                      porpoise_sched_weight_t w, porpoise_cal_t *out, uint32_t part)
{
    uint32_t i;
    uint32_t j;
    if (part == PORPOISE_CAL_CRC_HEAD) {
        out->ki = lerp32(lo->ki, hi->ki, w.num, w.den);
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            out->ks[i] = lerp32(lo->ks[i], hi->ks[i], w.num, w.den);
            out->ce[i] = lerp32(lo->ce[i], hi->ce[i], w.num, w.den);
        }
    } else if ((part == PORPOISE_CAL_CRC_A_TOP)
               || (part == PORPOISE_CAL_CRC_A_BOTTOM)) {
        uint32_t first = (part == PORPOISE_CAL_CRC_A_TOP) ? 0u : PORPOISE_CAL_A_PART_ROWS;
        for (i = first; i < (first + PORPOISE_CAL_A_PART_ROWS); i++) {
            for (j = 0u; j < PORPOISE_N_STATES; j++) {
                out->a[i][j] = lerp32(lo->a[i][j], hi->a[i][j], w.num, w.den);
            }
        }
    } else if (part == PORPOISE_CAL_CRC_B) {
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            for (j = 0u; j < PORPOISE_N_INPUTS; j++) {
                out->b[i][j] = lerp32(lo->b[i][j], hi->b[i][j], w.num, w.den);
            }
        }
    } else if (part == PORPOISE_CAL_CRC_TAIL) {
        out->u0 = lerp_counts(lo->u0, hi->u0, w.num, w.den);
        out->e0 = lerp_counts(lo->e0, hi->e0, w.num, w.den);
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            out->bias[i] = lerp_counts(lo->bias[i], hi->bias[i], w.num, w.den);
        }
    } else {
        /* no such part */
    }
}

/*
 * The grid interval around speed [counts] of a T that passed porpoise_sched_check (held at
 * the ends: the first interval at weight 0 / 1 at or below the first speed, the last at
 * weight 1 / 1 at or above the last) into *lo and *hi, and its exact weight
 * (speed - v0) / (v1 - v0), returned (firmware_model.schedule_cal.bracket_counts).
 *
 * Scaling and overflow: speeds are uint16 counts; the weight's numerator and denominator
 * are differences of increasing counts, 0 <= num <= den <= 65535 and den >= 1 (unsigned).
 * The search stops at the last interval: speed < T->speed[n - 1] there.
 */
static porpoise_sched_weight_t bracket(const porpoise_sched_t *T, uint16_t speed,
                                       const porpoise_cal_t **lo, const porpoise_cal_t **hi)
{
    uint32_t last = T->n - 1u;
    uint32_t i = 0u;
    porpoise_sched_weight_t w = {0u, 1u};
    if (speed <= T->speed[0]) {
        w.num = 0u;
    } else if (speed >= T->speed[last]) {
        i = last - 1u;
        w.num = 1u;
    } else {
        while (T->speed[i + 1u] <= speed) {
            i++;
        }
        w.num = (uint32_t)speed - (uint32_t)T->speed[i];
        w.den = (uint32_t)T->speed[i + 1u] - (uint32_t)T->speed[i];
    }
    *lo = &T->point[i];
    *hi = &T->point[i + 1u];
    return w;
}

/*
 * The table at `speed` [counts] into out, whole, for a T that passed porpoise_sched_check:
 * the grid interval around speed and its exact weight (bracket), every scheduled field
 * interpolated, and out's crc32 recomputed: the same parts, in the same order, as a fill's
 * slices (porpoise_sched_slice). Equal to firmware_model.schedule_cal.coefficients_at. A
 * NULL T or out changes nothing. Not for a 100 us path (see docs/firmware.md for its
 * instructions on the M4): boot, tests, and the SIL driver's standalone controller.
 *
 * Scaling and overflow: see bracket, lerp_part and porpoise_cal_crc32_part.
 */
void porpoise_sched_at(const porpoise_sched_t *T, uint16_t speed, porpoise_cal_t *out)
{
    if ((T != NULL) && (out != NULL)) {
        const porpoise_cal_t *lo = NULL;
        const porpoise_cal_t *hi = NULL;
        porpoise_sched_weight_t w = bracket(T, speed, &lo, &hi);
        uint32_t crc = PORPOISE_CAL_CRC_INIT;
        uint32_t part;
        *out = *lo;
        for (part = 0u; part < PORPOISE_SCHED_SLICES; part++) {
            lerp_part(lo, hi, w, out, part);
            crc = porpoise_cal_crc32_part(crc, out, part);
        }
        out->crc32 = crc ^ PORPOISE_CAL_CRC_INIT;
    }
}

/*
 * A fill's two tables made the first point's (its fixed fields are every point's: the
 * fills write only the scheduled fields and the CRC), then porpoise_sched_fill_reset. At
 * boot, for a T that passed porpoise_sched_check.
 *
 * Scaling and overflow: copies.
 */
void porpoise_sched_fill_init(porpoise_sched_fill_t *F, const porpoise_sched_t *T)
{
    F->buf[0] = T->point[0];
    F->buf[1] = T->point[0];
    porpoise_sched_fill_reset(F, T);
}

/*
 * No fill in progress, the running table the first grid point's (which is the table at
 * the first grid speed exactly; the caller points the controller at T->point[0]).
 *
 * Scaling and overflow: stores of constants.
 */
void porpoise_sched_fill_reset(porpoise_sched_fill_t *F, const porpoise_sched_t *T)
{
    F->lo = &T->point[0];
    F->hi = &T->point[1];
    F->w.num = 0u;
    F->w.den = 1u;
    F->crc = PORPOISE_CAL_CRC_INIT;
    F->active = T->speed[0];
    F->target = T->speed[0];
    F->done = 0u;
    F->back = 0u;
}

/*
 * One slice of the table fill, run once per period after the frame's answer (see the
 * header): with no fill in progress and `held` [counts] not the running table's speed, a
 * fill of the back table starts at held (its interval and weight); a fill in progress does
 * its next part (the scheduled fields porpoise_cal_crc32_part's part covers, then that part
 * of the CRC). The slice that completes the fill (the PORPOISE_SCHED_SLICES-th) stores the
 * CRC and returns the filled table, now the running one (the other becomes the back one);
 * every other slice returns NULL. A fill runs at the speed it started at; a speed held
 * meanwhile starts the next fill.
 *
 * Scaling and overflow: see bracket, lerp_part and porpoise_cal_crc32_part; done counts
 * 0..PORPOISE_SCHED_SLICES, back is 0 or 1.
 */
const porpoise_cal_t *porpoise_sched_slice(porpoise_sched_fill_t *F, const porpoise_sched_t *T,
                                           uint16_t held)
{
    const porpoise_cal_t *filled = NULL;
    if ((F->done == 0u) && (held != F->active)) {
        F->target = held;
        F->w = bracket(T, held, &F->lo, &F->hi);
        F->crc = PORPOISE_CAL_CRC_INIT;
    }
    if ((F->done != 0u) || (held != F->active)) {
        porpoise_cal_t *out = &F->buf[F->back];
        uint32_t part = F->done;
        lerp_part(F->lo, F->hi, F->w, out, part);
        F->crc = porpoise_cal_crc32_part(F->crc, out, part);
        F->done = (uint8_t)(part + 1u);
        if (F->done == PORPOISE_SCHED_SLICES) {
            out->crc32 = F->crc ^ PORPOISE_CAL_CRC_INIT;
            filled = out;
            F->active = F->target;
            F->back = (uint8_t)(1u - F->back);
            F->done = 0u;
        }
    }
    return filled;
}
