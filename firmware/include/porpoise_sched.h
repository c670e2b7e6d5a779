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

porpoise_status_t porpoise_sched_check(const porpoise_sched_t *T);
void porpoise_sched_at(const porpoise_sched_t *T, uint16_t speed, porpoise_cal_t *out);

#endif /* PORPOISE_SCHED_H */
