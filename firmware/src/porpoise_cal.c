/*
 * The calibration check (porpoise_cal.h): the CRC-32 identity of a porpoise_cal_t and the
 * formats the step relies on, verified at init on the table the code will run on.
 */
#include "porpoise_cal.h"

#include <stddef.h>

#define ETA_MAX_LIMIT ((int64_t)0x4000000000000000) /* 2^62 */

/*
 * One byte into a CRC-32 register (reflected 0xEDB88320, a nibble at a time: NIBBLE[i] is
 * the register after four zero bits from i, so a byte costs two lookups instead of eight
 * conditional shifts; the schedule recomputes a table's CRC at every new speed,
 * porpoise_sched_at).
 *
 * Scaling and overflow: uint32 register and a byte; shifts of unsigned values only; the
 * table index is masked to 0..15.
 */
static uint32_t crc32_byte(uint32_t crc, uint8_t byte)
{
    static const uint32_t NIBBLE[16] = {
        0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
        0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
        0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu
    };
    uint32_t r = crc ^ (uint32_t)byte;
    r = (r >> 4) ^ NIBBLE[r & 0xFu];
    r = (r >> 4) ^ NIBBLE[r & 0xFu];
    return r;
}

/*
 * The low `bytes` bytes of v, least significant first (little endian).
 *
 * Scaling and overflow: v is the field's two's-complement bit pattern as uint64 (a
 * conversion C99 6.3.1.3 defines for negative values); unsigned shifts only.
 */
static uint32_t crc32_le(uint32_t crc, uint64_t v, uint32_t bytes)
{
    uint32_t r = crc;
    uint32_t i;
    uint64_t rest = v;
    for (i = 0u; i < bytes; i++) {
        r = crc32_byte(r, (uint8_t)(rest & 0xFFu));
        rest >>= 8u;
    }
    return r;
}

/*
 * The CRC-32 register after the low `bytes` bytes of v, little endian: the serialisation
 * step of every table's identity (this file's and porpoise_laser_cal_crc32's).
 *
 * Scaling and overflow: see crc32_le.
 */
uint32_t porpoise_crc32_le(uint32_t crc, uint64_t v, uint32_t bytes)
{
    return crc32_le(crc, v, bytes);
}

/*
 * The CRC-32 register after one part of cal's serialisation (PORPOISE_CAL_CRC_HEAD to
 * PORPOISE_CAL_CRC_TAIL, in declaration order: firmware_model/cal_layout.py CAL_FIELDS),
 * from crc: the parts in order from 0xFFFFFFFF, then a final XOR with 0xFFFFFFFF, are
 * porpoise_cal_crc32. A part out of range leaves crc as it is. The schedule's table fill
 * (porpoise_sched.c) runs one part per 100 us slice.
 *
 * Scaling and overflow: bit patterns only (signed fields converted to uint64, defined
 * modulo 2^64), uint32 register.
 */
uint32_t porpoise_cal_crc32_part(uint32_t crc, const porpoise_cal_t *cal, uint32_t part)
{
    uint32_t c = crc;
    uint32_t i;
    uint32_t j;
    if (part == PORPOISE_CAL_CRC_HEAD) {
        c = crc32_le(c, cal->format, 4u);
        c = crc32_le(c, cal->hash32, 4u);
        c = crc32_le(c, cal->warmup, 4u);
        c = crc32_le(c, cal->delay, 1u);
        c = crc32_le(c, cal->eta_extra, 1u);
        c = crc32_le(c, cal->sh_u, 1u);
        c = crc32_le(c, cal->sh_e, 1u);
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            c = crc32_le(c, cal->sh_x[i], 1u);
        }
        c = crc32_le(c, (uint64_t)(int64_t)cal->u_lim, 2u);
        c = crc32_le(c, (uint64_t)(int64_t)cal->acc_max, 2u);
        c = crc32_le(c, cal->pot_max, 2u);
        c = crc32_le(c, (uint64_t)(int64_t)cal->ki, 4u);
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            c = crc32_le(c, (uint64_t)(int64_t)cal->ks[i], 4u);
        }
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            c = crc32_le(c, (uint64_t)(int64_t)cal->ce[i], 4u);
        }
    } else if ((part == PORPOISE_CAL_CRC_A_TOP)
               || (part == PORPOISE_CAL_CRC_A_BOTTOM)) {
        uint32_t first = (part == PORPOISE_CAL_CRC_A_TOP) ? 0u : PORPOISE_CAL_A_PART_ROWS;
        for (i = first; i < (first + PORPOISE_CAL_A_PART_ROWS); i++) {
            for (j = 0u; j < PORPOISE_N_STATES; j++) {
                c = crc32_le(c, (uint64_t)(int64_t)cal->a[i][j], 4u);
            }
        }
    } else if (part == PORPOISE_CAL_CRC_B) {
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            for (j = 0u; j < PORPOISE_N_INPUTS; j++) {
                c = crc32_le(c, (uint64_t)(int64_t)cal->b[i][j], 4u);
            }
        }
    } else if (part == PORPOISE_CAL_CRC_TAIL) {
        c = crc32_le(c, (uint64_t)cal->u0, 8u);
        c = crc32_le(c, (uint64_t)cal->e0, 8u);
        c = crc32_le(c, (uint64_t)cal->eta_max, 8u);
        for (i = 0u; i < PORPOISE_N_STATES; i++) {
            c = crc32_le(c, (uint64_t)cal->bias[i], 8u);
        }
    } else {
        /* no such part: the register as it is */
    }
    return c;
}

/*
 * CRC-32 of every field of cal but crc32, in declaration order (firmware_model/
 * cal_layout.py CAL_FIELDS), each in its C width, little endian; equal to zlib.crc32 of
 * that serialisation: every part of porpoise_cal_crc32_part in order.
 *
 * Scaling and overflow: see porpoise_cal_crc32_part.
 */
uint32_t porpoise_cal_crc32(const porpoise_cal_t *cal)
{
    uint32_t c = PORPOISE_CAL_CRC_INIT;
    uint32_t part;
    for (part = 0u; part < PORPOISE_CAL_CRC_PARTS; part++) {
        c = porpoise_cal_crc32_part(c, cal, part);
    }
    return c ^ PORPOISE_CAL_CRC_INIT;
}

/*
 * Whether a shift count is one the step can apply (0..62).
 *
 * Scaling and overflow: a comparison only.
 */
static int32_t shift_ok(uint8_t sh)
{
    return (sh <= 62u) ? 1 : 0;
}

/*
 * The formats of the generated header's _Static_asserts, checked on a table at run time
 * (one handed over at run time never passed the compiler).
 *
 * Scaling and overflow: comparisons; 1 << eta_extra in uint64 only for
 * 1 <= eta_extra <= 62; the modulo and the division of the positive eta_max are exact.
 */
static int32_t formats_ok(const porpoise_cal_t *cal)
{
    int32_t ok = 1;
    uint32_t i;
    if ((cal->delay > 1u) || (cal->warmup < 1u) || (cal->warmup == UINT32_MAX)) {
        ok = 0;
    }
    if ((cal->eta_extra < 1u) || (cal->eta_extra > 62u)) {
        ok = 0;
    } else if ((cal->eta_max <= 0) || (cal->eta_max > ETA_MAX_LIMIT)) {
        ok = 0;
    } else {
        uint64_t unit = (uint64_t)1u << cal->eta_extra;
        uint64_t eta_max = (uint64_t)cal->eta_max; /* positive here */
        if (((eta_max % unit) != 0u) || ((eta_max / unit) > (uint64_t)INT32_MAX)) {
            ok = 0;
        }
    }
    if ((shift_ok(cal->sh_u) == 0) || (shift_ok(cal->sh_e) == 0)) {
        ok = 0;
    }
    for (i = 0u; i < PORPOISE_N_STATES; i++) {
        if (shift_ok(cal->sh_x[i]) == 0) {
            ok = 0;
        }
    }
    if ((cal->u_lim < 1) || (cal->acc_max < 1) || (cal->pot_max < 1u) || (cal->ki == 0)) {
        ok = 0;
    }
    return ok;
}

/*
 * PORPOISE_OK when cal may run: its layout version is this code's, its CRC-32 matches its
 * tables, and its formats are those the step relies on.
 *
 * Scaling and overflow: see porpoise_cal_crc32 and formats_ok.
 */
porpoise_status_t porpoise_cal_check(const porpoise_cal_t *cal)
{
    porpoise_status_t st = PORPOISE_OK;
    if (cal == NULL) {
        st = PORPOISE_E_NULL;
    } else if (cal->format != PORPOISE_CODE_CAL_FORMAT) {
        st = PORPOISE_E_CAL_FORMAT;
    } else if (porpoise_cal_crc32(cal) != cal->crc32) {
        st = PORPOISE_E_CAL_CRC;
    } else if (formats_ok(cal) == 0) {
        st = PORPOISE_E_CAL_RANGE;
    } else {
        /* fit to run */
    }
    return st;
}
