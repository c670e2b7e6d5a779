/*
 * The speed schedule: one porpoise_cal_t per grid speed, interpolated in integers.
 * C port of firmware_model/schedule_cal.py (check_points / coefficients_at), bit for bit
 * (tests/test_c_schedule.py).
 *
 * A schedule is n tables at n strictly increasing speeds (uint16 counts of
 * PORPOISE_SPEED_LSB_CENTI_KMH / 100 km/h). Every table carries the same formats, limits
 * and identity (hash32: the schedule's); only the fields below change with speed:
 * a, b, bias, ks, ki, u0, ce, e0. porpoise_sched_at writes the table at a speed into a
 * table the controller runs on (its crc32 recomputed, so it passes porpoise_cal_check):
 * the grid point's table exactly at a grid speed, linear in between, held at the ends.
 *
 * A running ECU never computes a whole table in one call: porpoise_sched_fill_t holds two
 * tables, the one the controller runs and the one being filled, and porpoise_sched_slice
 * fills the second for a new held speed in PORPOISE_SCHED_SLICES slices (one per accepted
 * SensorData frame, after its answer), the running table untouched; the slice that
 * completes the fill returns the new table, which the caller switches the controller to
 * (one pointer store) before the next frame. firmware_model/schedule_fill.py is the model.
 */
#ifndef PORPOISE_SCHED_H
#define PORPOISE_SCHED_H

#include <stdint.h>
#include "porpoise_cal.h"
#include "porpoise_types.h"

/* Most grid points (firmware_model.schedule_cal.MAX_POINTS). */
#define PORPOISE_SCHED_MAX_POINTS 16u
/* Speed resolution [0.01 km/h per count] (firmware_model.schedule_cal.SPEED_LSB_KMH). */
#define PORPOISE_SPEED_LSB_CENTI_KMH 1u

typedef struct {
    uint32_t n;                  /* grid points, 2..PORPOISE_SCHED_MAX_POINTS */
    const uint16_t *speed;       /* n grid speeds [counts], strictly increasing */
    const porpoise_cal_t *point; /* n tables, one per grid speed */
} porpoise_sched_t;

/* Slices of one table fill: one per part of the table's CRC-32 (PORPOISE_CAL_CRC_PARTS;
 * firmware_model.schedule_fill.FILL_SLICES). */
#define PORPOISE_SCHED_SLICES PORPOISE_CAL_CRC_PARTS

/* A speed's exact weight in its grid interval, num / den (firmware_model.schedule_cal.
 * bracket_counts): 0 <= num <= den <= 65535, den >= 1. */
typedef struct {
    uint32_t num; /* the speed above the interval's first grid speed [counts] */
    uint32_t den; /* the interval's width [counts] */
} porpoise_sched_weight_t;

typedef struct {
    porpoise_cal_t buf[2];      /* the two tables; their fixed fields are the first point's */
    const porpoise_cal_t *lo;   /* the fill's grid interval: its two tables */
    const porpoise_cal_t *hi;
    porpoise_sched_weight_t w;  /* the fill's weight in that interval */
    uint32_t crc;               /* the fill's CRC-32 register */
    uint16_t active;            /* the speed of the table the controller runs [counts] */
    uint16_t target;            /* the speed being filled [counts] */
    uint8_t done;               /* slices of the fill done; 0: no fill in progress */
    uint8_t back;               /* the index in buf of the table being filled */
} porpoise_sched_fill_t;

porpoise_status_t porpoise_sched_check(const porpoise_sched_t *T);
void porpoise_sched_at(const porpoise_sched_t *T, uint16_t speed, porpoise_cal_t *out);
void porpoise_sched_fill_init(porpoise_sched_fill_t *F, const porpoise_sched_t *T);
void porpoise_sched_fill_reset(porpoise_sched_fill_t *F, const porpoise_sched_t *T);
const porpoise_cal_t *porpoise_sched_slice(porpoise_sched_fill_t *F, const porpoise_sched_t *T,
                                           uint16_t held);

#endif /* PORPOISE_SCHED_H */
