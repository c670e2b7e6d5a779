/*
 * The speed input (porpoise_speed.h): C port of firmware_model/speed_input.py, bit for bit
 * (tests/test_c_speed.py).
 */
#include "porpoise_speed.h"

/*
 * Back to the state after a reset: holding initial_counts (the schedule's first grid
 * speed), no valid frame seen, fresh, counters zero.
 *
 * Scaling and overflow: stores only; initial_counts is a uint16 speed count.
 */
void porpoise_speed_reset(porpoise_speed_t *S, uint16_t initial_counts)
{
    S->held = initial_counts;
    S->ticks = 0u;
    S->valid_seen = 0u;
    S->stale = 0u;
    S->timeouts = 0u;
    S->implausible = 0u;
}

/*
 * A VehicleSpeed frame that passed its E2E check, carrying counts: refused (counted,
 * PORPOISE_SPEED_IMPLAUSIBLE) above PORPOISE_SPEED_MAX_COUNTS or, once a valid frame was
 * seen, when |counts - held| exceeds PORPOISE_SPEED_STEP_MAX_COUNTS (ticks + 1); else held,
 * fresh, ticks 0, and PORPOISE_SPEED_CHANGED when the held speed moved (SAME otherwise).
 *
 * Scaling and overflow: counts and held are uint16 counts of one scaling; their difference
 * is formed in int32 (within +/-65535, so its negation is defined) and the limit
 * 400 (ticks + 1) <= 102400 in int32: no overflow. The implausible count wraps at 2^32
 * (uint32 arithmetic, defined modulo 2^32), as the model's counter does.
 */
porpoise_speed_verdict_t porpoise_speed_frame(porpoise_speed_t *S, uint16_t counts)
{
    porpoise_speed_verdict_t verdict = PORPOISE_SPEED_SAME;
    int32_t step = (int32_t)counts - (int32_t)S->held;
    int32_t mag = (step < 0) ? -step : step;
    int32_t limit = (int32_t)PORPOISE_SPEED_STEP_MAX_COUNTS * ((int32_t)S->ticks + 1);
    if ((counts > PORPOISE_SPEED_MAX_COUNTS) || ((S->valid_seen == 1u) && (mag > limit))) {
        S->implausible = S->implausible + 1u;
        verdict = PORPOISE_SPEED_IMPLAUSIBLE;
    } else {
        S->held = counts;
        S->ticks = 0u;
        S->valid_seen = 1u;
        S->stale = 0u;
        if (step != 0) {
            verdict = PORPOISE_SPEED_CHANGED;
        }
    }
    return verdict;
}

/*
 * The 10 ms tick: one more tick since the last valid frame; stale, the entry counted once,
 * when more than PORPOISE_SPEED_TIMEOUT_TICKS have passed.
 *
 * Scaling and overflow: ticks saturates at PORPOISE_SPEED_TICKS_MAX (it is incremented
 * only below it, so the uint8 never wraps); the timeout count wraps at 2^32 (uint32
 * arithmetic, defined modulo 2^32), as the model's counter does.
 */
void porpoise_speed_tick(porpoise_speed_t *S)
{
    if (S->ticks < PORPOISE_SPEED_TICKS_MAX) {
        S->ticks = (uint8_t)(S->ticks + 1u);
    }
    if ((S->ticks > PORPOISE_SPEED_TIMEOUT_TICKS) && (S->stale == 0u)) {
        S->stale = 1u;
        S->timeouts = S->timeouts + 1u;
    }
}
