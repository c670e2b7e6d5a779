/*
 * The speed schedule (porpoise_sched.h): C port of firmware_model/schedule_cal.py, bit for
 * bit (tests/test_c_schedule.py), with the primitives of porpoise_fixed.h only.
 */
#include "porpoise_sched.h"

#include <stddef.h>
#include "porpoise_fixed.h"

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
 * One int32 coefficient between lo and hi at weight w.
 *
 * Scaling and overflow: porpoise_lerp's result lies between lo and hi, so it fits int32
 * and the narrowing conversion is exact.
 */
static int32_t lerp32(int32_t lo, int32_t hi, uint32_t w)
{
    return (int32_t)porpoise_lerp((int64_t)lo, (int64_t)hi, w);
}

/*
 * out = lo with every scheduled field interpolated towards hi at weight w.
 *
 * Scaling and overflow: each field keeps its format (the same in lo and hi); see
 * porpoise_lerp and lerp32.
 */
static void lerp_table(const porpoise_cal_t *lo, const porpoise_cal_t *hi, uint32_t w,
                       porpoise_cal_t *out)
{
    uint32_t i;
    uint32_t j;
    *out = *lo;
    out->ki = lerp32(lo->ki, hi->ki, w);
    out->u0 = porpoise_lerp(lo->u0, hi->u0, w);
    out->e0 = porpoise_lerp(lo->e0, hi->e0, w);
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        out->ks[i] = lerp32(lo->ks[i], hi->ks[i], w);
        out->ce[i] = lerp32(lo->ce[i], hi->ce[i], w);
        out->bias[i] = porpoise_lerp(lo->bias[i], hi->bias[i], w);
        for (j = 0u; j < PORPOISE_N_STATES; j++) {
            out->a[i][j] = lerp32(lo->a[i][j], hi->a[i][j], w);
        }
        for (j = 0u; j < PORPOISE_N_INPUTS; j++) {
            out->b[i][j] = lerp32(lo->b[i][j], hi->b[i][j], w);
        }
    }
}

/*
 * The table at `speed` [counts] into out, for a T that passed porpoise_sched_check: the
 * grid interval around speed (held at the ends: the first table at or below the first
 * speed, the last at or above the last), its Q15 weight, every scheduled field
 * interpolated, and out's crc32 recomputed. Equal to firmware_model.schedule_cal.
 * coefficients_at. A NULL T or out changes nothing.
 *
 * Scaling and overflow: speeds are uint16 counts; the weight has PORPOISE_WEIGHT_BITS
 * fractional bits (porpoise_interp_weight, unsigned); the fields as lerp_table. The
 * bracket search stops at the last interval: speed < T->speed[n - 1] there.
 */
void porpoise_sched_at(const porpoise_sched_t *T, uint16_t speed, porpoise_cal_t *out)
{
    if ((T != NULL) && (out != NULL)) {
        uint32_t last = T->n - 1u;
        uint32_t i = 0u;
        uint32_t w;
        if (speed <= T->speed[0]) {
            w = 0u;
        } else if (speed >= T->speed[last]) {
            i = last - 1u;
            w = PORPOISE_WEIGHT_ONE;
        } else {
            while (T->speed[i + 1u] <= speed) {
                i++;
            }
            w = porpoise_interp_weight(speed, T->speed[i], T->speed[i + 1u]);
        }
        lerp_table(&T->point[i], &T->point[i + 1u], w, out);
        out->crc32 = porpoise_cal_crc32(out);
    }
}
