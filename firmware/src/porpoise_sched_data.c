/*
 * The shipped speed schedule's tables, defined once (firmware_model/data/
 * porpoise_schedule.h, `porpoise calibrate --schedule`).
 */
#define PORPOISE_SCHED_DEFINE
#include "porpoise_schedule.h"
