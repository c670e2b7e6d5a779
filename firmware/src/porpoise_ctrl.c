/*
 * The controller step (porpoise_ctrl.h): C port of firmware_model/controller.py, bit for
 * bit (tests/test_c_controller.py), with the primitives of porpoise_fixed.h only.
 *
 * Formats (firmware_model/calibration.py): s_i int32 with fx_i fractional bits; every
 * accumulator int64; s_i' = sat32(rshift_round(acc_i, sh_x[i])); the integrator eta is
 * int64 with eta_extra bits below its int32 top word.
 */
#include "porpoise_ctrl.h"

#include <stddef.h>
#include "porpoise_fixed.h"

/*
 * One more event of a diagnostic counter.
 *
 * Scaling and overflow: the count saturates (porpoise_count_up).
 */
static void count_diag(porpoise_ctrl_t *S, porpoise_diag_t which)
{
    uint32_t i = (uint32_t)which;
    S->diag[i] = porpoise_count_up(S->diag[i]);
}

/*
 * Saturating store of a state: sat32, counting a saturation.
 *
 * Scaling and overflow: keeps the scaling of x; the range analysis proves the stores never
 * saturate (a count would make the supervisor fail safe: fault INTERNAL).
 */
static int32_t store(porpoise_ctrl_t *S, int64_t x)
{
    int32_t y = porpoise_sat32(x);
    if ((int64_t)y != x) {
        count_diag(S, PORPOISE_DIAG_STORE_SATURATIONS);
    }
    return y;
}

/*
 * The integrator that makes the first RUN command the passive 0 N (bumpless transfer).
 *
 * Scaling and overflow: acc is the command accumulator before the integral term (sh_u
 * fractional bits, below 2^62 by the range analysis, so -acc is defined); -acc / ki,
 * rounded, is the integrator's top word; it is saturated to +/-eta_max / 2^eta_extra
 * (exact: the calibration check proves eta_max a multiple of 2^eta_extra), then scaled by
 * 2^eta_extra: the product stays within +/-eta_max <= 2^62. Equal to the model's
 * firmware_model.controller._preset.
 */
static int64_t preset(int64_t acc, const porpoise_cal_t *k)
{
    int64_t hi = porpoise_asr64(k->eta_max, k->eta_extra);
    int64_t q = porpoise_div_round(-acc, (int64_t)k->ki);
    return porpoise_scale_pow2(porpoise_sat(q, -hi, hi), k->eta_extra);
}

/*
 * The force command [counts] in RUN, and the direction it saturated in (+1, -1, 0).
 *
 * Scaling and overflow: acc = u0 + sum ks_i s_i + ki eta_hi with sh_u fractional bits,
 * int64 (bounded below 2^62 by the range analysis: 2 bits of headroom); eta_hi, the
 * integrator's rounded top word, is within +/-eta_max / 2^eta_extra <= INT32_MAX. The
 * command is acc >> sh_u rounded, saturated to +/-u_lim.
 */
static int64_t command(porpoise_ctrl_t *S, const porpoise_cal_t *k, int32_t *sat_dir)
{
    int64_t acc = k->u0;
    int64_t u;
    uint32_t i;
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        acc = porpoise_mac(acc, k->ks[i], S->s[i]);
    }
    if (S->ticks == k->warmup) { /* bumpless transfer into RUN */
        S->eta = preset(acc, k);
    }
    acc = porpoise_mac(acc, k->ki, (int32_t)porpoise_rshift_round(S->eta, k->eta_extra));
    u = porpoise_rshift_round(acc, k->sh_u);
    *sat_dir = 0;
    if ((u > (int64_t)k->u_lim) || (u < -(int64_t)k->u_lim)) {
        count_diag(S, PORPOISE_DIAG_OUTPUT_SATURATIONS);
        if (u > 0) {
            *sat_dir = 1;
        } else {
            *sat_dir = -1;
        }
        u = porpoise_sat(u, -(int64_t)k->u_lim, (int64_t)k->u_lim);
    }
    return u;
}

/*
 * Whether the integrator may take inc while the command is saturated in sat_dir: only what
 * moves the command back inside (conditional-integration anti-windup).
 *
 * Scaling and overflow: sign comparisons only.
 */
static int32_t unwinds(int32_t ki, int64_t inc, int32_t sat_dir)
{
    int32_t r = 0;
    if (sat_dir < 0) {
        if ((ki > 0) == (inc > 0)) {
            r = 1;
        }
    } else {
        if ((ki > 0) == (inc < 0)) {
            r = 1;
        }
    }
    return r;
}

/*
 * Back to power-on: estimate at the design equilibrium, integrator empty, WARMUP, counters
 * cleared. The coefficient table stays.
 *
 * Scaling and overflow: stores of zero only.
 */
void porpoise_ctrl_reset(porpoise_ctrl_t *S)
{
    uint32_t i;
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        S->s[i] = 0;
    }
    S->eta = 0;
    S->u_hist[0] = 0;
    S->u_hist[1] = 0;
    S->ticks = 0u;
    for (i = 0u; i < PORPOISE_N_DIAG; i++) {
        S->diag[i] = 0u;
    }
}

/*
 * Check cal (porpoise_cal_check) and reset S onto it. On any other result than PORPOISE_OK
 * the instance has no table and refuses to run: its step commands the passive 0 N.
 *
 * Scaling and overflow: see porpoise_cal_check.
 */
porpoise_status_t porpoise_ctrl_init(porpoise_ctrl_t *S, const porpoise_cal_t *cal)
{
    porpoise_status_t st = PORPOISE_E_NULL;
    if (S != NULL) {
        st = porpoise_cal_check(cal);
        S->cal = (st == PORPOISE_OK) ? cal : NULL;
        porpoise_ctrl_reset(S);
    }
    return st;
}

/*
 * The current mode: RUN once the warm-up's samples have passed.
 *
 * Scaling and overflow: a comparison of counts (ticks saturates, so RUN is never left).
 */
porpoise_mode_t porpoise_ctrl_mode(const porpoise_ctrl_t *S)
{
    porpoise_mode_t m = PORPOISE_MODE_WARMUP;
    if ((S->cal != NULL) && (S->ticks >= S->cal->warmup)) {
        m = PORPOISE_MODE_RUN;
    }
    return m;
}

/*
 * One 100 us sample on the table k (porpoise_ctrl_step's and porpoise_ctrl_step_fields'
 * work; firmware_model.controller.step_fields), with the integrator's source: on_estimate
 * nonzero integrates the estimate's error e0 + e_offset + ce . s, else the increment
 * other_inc (0: none).
 *
 * Scaling and overflow: the inputs are clamped to [-acc_max, acc_max] and [0, pot_max]
 * (and counted); acc_i = bias_i + sum_j a_ij s_j + sum_m b_im w_m in int64 with the row's
 * shift, bounded with 7-10 bits of headroom by the range analysis; the stores saturate
 * (proof: never); e_offset has e0's format (f_eta + eta_extra + sh_e fractional bits),
 * other_inc the integrator's (f_eta + eta_extra), their ranges in the laser calibration's
 * proof (firmware_model/laser_proof.py); the increment (e >> sh_e rounded, or other_inc)
 * goes through the same anti-windup and the integrator saturates at +/-eta_max. The
 * command is within [-u_lim, u_lim], an int16.
 */
static int16_t step(porpoise_ctrl_t *S, const porpoise_cal_t *k, int32_t acc_counts,
                   int32_t pot_counts, int32_t on_estimate, int64_t e_offset,
                   int64_t other_inc)
{
    int64_t u = 0;
    int32_t sat_dir = 0;
    int32_t next[PORPOISE_N_STATES];
    int32_t acc_in;
    int32_t pot_in;
    int32_t u_act;
    int32_t u_meas;
    int32_t running;
    int64_t e;
    int64_t inc;
    uint32_t i;
    uint32_t j;
    acc_in = (int32_t)porpoise_sat(acc_counts, -(int64_t)k->acc_max, (int64_t)k->acc_max);
    pot_in = (int32_t)porpoise_sat(pot_counts, 0, (int64_t)k->pot_max);
    if ((acc_in != acc_counts) || (pot_in != pot_counts)) {
        count_diag(S, PORPOISE_DIAG_INPUT_CLAMPS);
    }
    running = 0;
    if (S->ticks >= k->warmup) {
        running = 1;
    }
    if (running != 0) {
        u = command(S, k, &sat_dir);
    }
    if (k->delay == 0u) {
        u_act = (int32_t)u;
        u_meas = S->u_hist[0];
    } else {
        u_act = S->u_hist[0];
        u_meas = S->u_hist[1];
    }
    e = k->e0 + e_offset;
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        e = porpoise_mac(e, k->ce[i], S->s[i]);
    }
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        int64_t acc = k->bias[i];
        for (j = 0u; j < PORPOISE_N_STATES; j++) {
            acc = porpoise_mac(acc, k->a[i][j], S->s[j]);
        }
        acc = porpoise_mac(acc, k->b[i][0], u_act);
        acc = porpoise_mac(acc, k->b[i][1], u_meas);
        acc = porpoise_mac(acc, k->b[i][2], acc_in);
        acc = porpoise_mac(acc, k->b[i][3], pot_in);
        next[i] = store(S, porpoise_rshift_round(acc, k->sh_x[i]));
    }
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        S->s[i] = next[i];
    }
    inc = other_inc;
    if (on_estimate != 0) {
        inc = porpoise_rshift_round(e, k->sh_e);
    }
    if ((running != 0) && (inc != 0) && ((sat_dir == 0) || (unwinds(k->ki, inc, sat_dir) != 0))) {
        int64_t total = S->eta + inc;
        int64_t clamped = porpoise_sat(total, -k->eta_max, k->eta_max);
        if (clamped != total) {
            count_diag(S, PORPOISE_DIAG_STORE_SATURATIONS);
        }
        S->eta = clamped;
    }
    S->u_hist[1] = S->u_hist[0];
    S->u_hist[0] = (int16_t)u;
    S->ticks = porpoise_count_up(S->ticks);
    return (int16_t)u;
}

/*
 * One 100 us sample: raw sensor counts in, force command [counts] out; the passive 0 N,
 * and nothing else, on an instance whose init refused its table.
 *
 * Scaling and overflow: see step.
 */
int16_t porpoise_ctrl_step(porpoise_ctrl_t *S, int32_t acc_counts, int32_t pot_counts)
{
    int16_t u = 0;
    if (S->cal != NULL) {
        u = step(S, S->cal, acc_counts, pot_counts, 1, 0, 0);
    }
    return u;
}

/*
 * One 100 us sample with the integrator's source given (firmware_model.controller.
 * step_fields; porpoise_ctrl_step is this with on_estimate 1, e_offset and other_inc 0):
 * the two-sensor step of the laser firmware (porpoise_laser.h). The passive 0 N, and
 * nothing else, on an instance whose init refused its table.
 *
 * Scaling and overflow: see step.
 */
int16_t porpoise_ctrl_step_fields(porpoise_ctrl_t *S, int32_t acc_counts, int32_t pot_counts,
                                  int32_t on_estimate, int64_t e_offset, int64_t other_inc)
{
    int16_t u = 0;
    if (S->cal != NULL) {
        u = step(S, S->cal, acc_counts, pot_counts, on_estimate, e_offset, other_inc);
    }
    return u;
}
