/*
 * The scheduled ECU's speed input: which vehicle speed its tables are interpolated at.
 * C port of firmware_model/speed_input.py (speed_reset / speed_frame / speed_tick), bit for
 * bit (tests/test_c_speed.py); the rules are that module's:
 *
 *   - plausible: a speed above PORPOISE_SPEED_MAX_COUNTS, or one that differs from the held
 *     speed by more than PORPOISE_SPEED_STEP_MAX_COUNTS per 10 ms tick elapsed since the
 *     last valid frame (ticks + 1), is refused and counted (implausible); the held speed
 *     stays. Before the first valid frame of a run only the maximum applies;
 *   - timeout: more than PORPOISE_SPEED_TIMEOUT_TICKS ticks without a valid frame make the
 *     input stale, the entry counted once per episode (timeouts); the next valid frame
 *     makes it fresh again;
 *   - fallback: the tables stay at the last valid speed (the schedule's first grid speed
 *     before any).
 *
 * porpoise_speed_frame takes a VehicleSpeed frame that passed its DLC and E2E check;
 * porpoise_speed_tick is the ECU's 10 ms task. Speeds are uint16 counts of 0.01 km/h
 * (PORPOISE_SPEED_LSB_CENTI_KMH, the grid's unit).
 */
#ifndef PORPOISE_SPEED_H
#define PORPOISE_SPEED_H

#include <stdint.h>

/* firmware_model.speed_input's constants */
#define PORPOISE_SPEED_MAX_COUNTS 40000u     /* 400 km/h: the highest plausible speed */
#define PORPOISE_SPEED_STEP_MAX_COUNTS 400u  /* 4 km/h: the largest step per 10 ms */
#define PORPOISE_SPEED_TIMEOUT_TICKS 3u      /* ticks tolerated without a valid frame */
#define PORPOISE_SPEED_TICKS_MAX 255u        /* where ticks saturates */

/* firmware_model.speed_input.SpeedVerdict: porpoise_speed_frame's result */
typedef enum {
    PORPOISE_SPEED_SAME = 0,       /* valid, the held speed unchanged */
    PORPOISE_SPEED_CHANGED = 1,    /* valid, a new held speed: interpolate the tables anew */
    PORPOISE_SPEED_IMPLAUSIBLE = 2 /* refused; the held speed stays */
} porpoise_speed_verdict_t;

/* firmware_model.speed_input.SpeedSlot, in that order */
typedef struct {
    uint16_t held;        /* the speed the tables are at [counts] */
    uint8_t ticks;        /* 10 ms ticks since the last valid frame, saturating at 255 */
    uint8_t valid_seen;   /* 1: a valid frame came since the reset */
    uint8_t stale;        /* 1: no valid frame for more than PORPOISE_SPEED_TIMEOUT_TICKS */
    uint32_t timeouts;    /* entries into stale since the reset, wrapping at 2^32 */
    uint32_t implausible; /* frames refused as implausible since the reset, wrapping */
} porpoise_speed_t;

void porpoise_speed_reset(porpoise_speed_t *S, uint16_t initial_counts);
porpoise_speed_verdict_t porpoise_speed_frame(porpoise_speed_t *S, uint16_t counts);
void porpoise_speed_tick(porpoise_speed_t *S);

#endif /* PORPOISE_SPEED_H */
