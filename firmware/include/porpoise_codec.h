/*
 * The loop frames on the wire: SensorData and ActuatorCmd, packed byte by byte as the DBC
 * lays them out (can_dbc/porpoise.dbc; little-endian 16-bit fields after the CRC and
 * counter bytes), and the scheduled ECU's VehicleSpeed frame, checked like SensorData.
 * C port of hil/frames/codec.py's packers and check_loop_frame.
 */
#ifndef PORPOISE_CODEC_H
#define PORPOISE_CODEC_H

#include <stdint.h>
#include "porpoise_e2e.h"

#define PORPOISE_SENSOR_DLC 8u
#define PORPOISE_ACTUATOR_DLC 6u
#define PORPOISE_VEHICLE_SPEED_DLC 4u

/* The E2E data IDs of the loop frames and of VehicleSpeed (the DBC's E2EDataId;
 * tests/test_c_ecu_node.py checks them and the DLCs against it). */
#define PORPOISE_SENSOR_DATA_ID 0x1020u
#define PORPOISE_ACTUATOR_DATA_ID 0x1010u
#define PORPOISE_VEHICLE_SPEED_DATA_ID 0x1030u

/* hil.frames.codec.RxCode: accepted (two kinds), or why a frame is not */
typedef enum {
    PORPOISE_RX_OK = 0,
    PORPOISE_RX_OK_SOME_LOST = 1, /* accepted after a counter jump within the limit */
    PORPOISE_RX_BAD_DLC = 2,
    PORPOISE_RX_BAD_CRC = 3,
    PORPOISE_RX_WRONG_SEQUENCE = 4, /* repeated, or a counter jump the receiver refuses */
    PORPOISE_RX_NOT_READY = 255     /* C only: the ECU refused its calibration at init */
} porpoise_rx_code_t;

typedef struct {
    uint8_t counter;
    uint16_t cycle;
    int16_t acc;
    uint16_t pot;
} porpoise_sensor_sample_t;

typedef struct {
    uint8_t counter;
    uint16_t cycle_echo;
    int16_t force;
} porpoise_actuator_cmd_t;

typedef struct {
    uint8_t counter;
    uint16_t speed; /* [counts of 0.01 km/h] */
} porpoise_vehicle_speed_t;

void porpoise_unpack_sensor(const uint8_t data[PORPOISE_SENSOR_DLC],
                            porpoise_sensor_sample_t *out);
void porpoise_unpack_actuator(const uint8_t data[PORPOISE_ACTUATOR_DLC],
                              porpoise_actuator_cmd_t *out);
void porpoise_unpack_vehicle_speed(const uint8_t data[PORPOISE_VEHICLE_SPEED_DLC],
                                    porpoise_vehicle_speed_t *out);
void porpoise_pack_sensor(uint8_t out[PORPOISE_SENSOR_DLC], uint16_t data_id,
                          uint32_t counter, uint32_t cycle, int16_t acc, uint16_t pot);
void porpoise_pack_actuator(uint8_t out[PORPOISE_ACTUATOR_DLC], uint16_t data_id,
                            uint32_t counter, uint32_t cycle_echo, int16_t force);
porpoise_rx_code_t porpoise_check_loop_frame(porpoise_e2e_rx_t *rx, uint16_t data_id,
                                             uint8_t max_delta_counter, uint32_t size,
                                             const uint8_t *data, uint32_t dlc);

#endif /* PORPOISE_CODEC_H */
