/*
 * The calibration check: the identity and the formats of a porpoise_cal_t.
 *
 * porpoise_cal_t is declared by the generated header porpoise_calibration.h
 * (`porpoise calibrate --header`, firmware_model/calibration.py c_header). Its last field,
 * crc32, is the CRC-32 (IEEE 802.3, reflected 0xEDB88320, start and final XOR 0xFFFFFFFF)
 * of every field before it, serialised in order, each in its C width, little endian
 * (firmware_model/cal_layout.py). hash32 is the artefact's identity on the wire (the
 * CalibrationId frame); crc32 is the target's own check of the tables it will run on.
 */
#ifndef PORPOISE_CAL_H
#define PORPOISE_CAL_H

#include <stdint.h>
#include "porpoise_calibration.h"
#include "porpoise_types.h"

/* The layout version this code reads. */
#define PORPOISE_CODE_CAL_FORMAT 1u

#if PORPOISE_CAL_FORMAT != PORPOISE_CODE_CAL_FORMAT
#error "porpoise_calibration.h was generated for another porpoise_cal_t layout"
#endif

/* The CRC-32's start value and final XOR. */
#define PORPOISE_CAL_CRC_INIT 0xFFFFFFFFu

/* The parts of a table's CRC-32, in serialisation order (porpoise_cal_crc32_part): the
 * fields up to ce, a's top two rows, its bottom two, b, and u0 to bias. Unsigned macros,
 * not an enum: a part is a uint32_t counted 0..PORPOISE_CAL_CRC_PARTS - 1 (the fill's
 * slices), never a variable of its own type. */
#define PORPOISE_CAL_CRC_HEAD 0u
#define PORPOISE_CAL_CRC_A_TOP 1u
#define PORPOISE_CAL_CRC_A_BOTTOM 2u
#define PORPOISE_CAL_CRC_B 3u
#define PORPOISE_CAL_CRC_TAIL 4u
#define PORPOISE_CAL_CRC_PARTS 5u
/* The rows of a in each of its two parts (the first row of the bottom part). */
#define PORPOISE_CAL_A_PART_ROWS ((uint32_t)PORPOISE_N_STATES / 2u)

uint32_t porpoise_cal_crc32_part(uint32_t crc, const porpoise_cal_t *cal, uint32_t part);
uint32_t porpoise_crc32_le(uint32_t crc, uint64_t v, uint32_t bytes);
uint32_t porpoise_cal_crc32(const porpoise_cal_t *cal);
porpoise_status_t porpoise_cal_check(const porpoise_cal_t *cal);

#endif /* PORPOISE_CAL_H */
