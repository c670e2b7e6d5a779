/*
 * The controller step: integer observer and LQI, as CMSIS-DSP writes its filters.
 * C port of firmware_model/controller.py (fw_init / fw_reset / fw_step / fw_mode).
 *
 * An instance holds a pointer to its coefficient table (a porpoise_cal_t, checked by
 * porpoise_ctrl_init) and its state. After reset the observer starts at the design
 * equilibrium and the command stays at the passive 0 N for cal->warmup samples (WARMUP);
 * then RUN, entered bumplessly.
 */
#ifndef PORPOISE_CTRL_H
#define PORPOISE_CTRL_H

#include <stdint.h>
#include "porpoise_cal.h"
#include "porpoise_types.h"

#define PORPOISE_N_DIAG 3u

/* Indices of porpoise_ctrl_t.diag (firmware_model.controller.Diag). */
typedef enum {
    PORPOISE_DIAG_STORE_SATURATIONS = 0, /* a state or integrator store hit its word limit */
    PORPOISE_DIAG_INPUT_CLAMPS = 1,      /* a sensor count outside its range was clamped */
    PORPOISE_DIAG_OUTPUT_SATURATIONS = 2 /* the force command hit the actuator limit */
} porpoise_diag_t;

/* firmware_model.controller.Mode */
typedef enum {
    PORPOISE_MODE_WARMUP = 0,
    PORPOISE_MODE_RUN = 1
} porpoise_mode_t;

typedef struct {
    const porpoise_cal_t *cal;         /* coefficients; NULL: init refused, never runs */
    int32_t s[PORPOISE_N_STATES];      /* observer state */
    int64_t eta;                       /* integrator, eta_extra bits below its top word */
    int16_t u_hist[2];                 /* last two commands [counts], newest first */
    uint32_t ticks;                    /* samples since reset, saturating */
    uint32_t diag[PORPOISE_N_DIAG];    /* porpoise_diag_t counters, saturating */
} porpoise_ctrl_t;

porpoise_status_t porpoise_ctrl_init(porpoise_ctrl_t *S, const porpoise_cal_t *cal);
void porpoise_ctrl_reset(porpoise_ctrl_t *S);
int16_t porpoise_ctrl_step(porpoise_ctrl_t *S, int32_t acc_counts, int32_t pot_counts);
int16_t porpoise_ctrl_step_fields(porpoise_ctrl_t *S, int32_t acc_counts, int32_t pot_counts,
                                  int32_t on_estimate, int64_t e_offset, int64_t other_inc);
porpoise_mode_t porpoise_ctrl_mode(const porpoise_ctrl_t *S);

#endif /* PORPOISE_CTRL_H */
