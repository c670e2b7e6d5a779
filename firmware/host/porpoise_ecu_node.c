/*
 * porpoise_ecu_node: the C firmware as an ECU on raw SocketCAN, no Python
 * (`porpoise ecu --impl c`, `make hil ECU=c`).
 *
 *   porpoise_ecu_node CHANNEL [--timeout S] [--ready-file PATH] [--rcvbuf BYTES]
 *                     [--status-each-frame] [--schedule | --laser] [--busy-poll]
 *   porpoise_ecu_node --fd N [--timeout S] ...     (a socket already open: the host tests)
 *
 * It speaks the protocol of the Python ECU node (hil/nodes/ecu.py), frame for frame:
 *   - RunControl: DLC and E2E Profile 1 check on its own receiver (any counter jump), the
 *     command value; START and RESET reset the firmware (porpoise_ecu_reset) and announce
 *     the calibration (CalibrationId: the table's hash32 and the DBC's version), STOP ends
 *     the run with a last EcuStatus and the process; a refused one is counted and ignored;
 *   - SensorData during a run: porpoise_ecu_on_sensor_frame (the receive interrupt's work),
 *     the ActuatorCmd answer, an EcuStatus every 100 answered frames (the 10 ms task; with
 *     --status-each-frame also after every other SensorData frame of the run, answered or
 *     refused, so that the fault harness, hil/faults/external_ecu.py, knows the frame
 *     handled and the state it left); outside a run it is checked on the same receiver and
 *     ignored;
 *   - as the acceptance (hil/frames/acceptance.py) screens: error, remote and CAN FD frames
 *     and the DBC's frames of other nodes are ignored; a 29-bit identifier or one not in the
 *     DBC is counted in EcuStatus_RejUnknownId.
 * With --schedule the firmware runs the compiled-in speed schedule (porpoise_schedule,
 * porpoise_ecu_init_scheduled; refused at start if porpoise_sched_check fails): its
 * CalibrationId carries the schedule's hash32; VehicleSpeed frames are checked on their own
 * receiver (refusals in the SensorData counters) and, during a run, given to the speed
 * input (porpoise_ecu_on_speed_frame); the 10 ms task first ticks the speed input
 * (porpoise_ecu_on_status_tick), and every EcuStatus is followed by an EcuSpeed frame (at
 * STOP too, without a tick). Without it VehicleSpeed is ignored and no EcuSpeed is sent.
 * With --laser the firmware runs the compiled-in laser firmware (porpoise_laser_calibration
 * and porpoise_laser_table, porpoise_ecu_init_laser; refused at start if either table is):
 * its CalibrationId carries the laser firmware's hash32 (the Python laser node's,
 * hil/nodes/ecu_laser.py); LaserHeight frames are checked on their own receiver (refusals
 * in the SensorData counters and EcuLaser's) and, during a run, are the newest reading the
 * next SensorData frame's laser step takes (porpoise_ecu_on_laser_frame); every EcuStatus
 * is followed by an EcuLaser frame (at STOP too). Without it LaserHeight is ignored and no
 * EcuLaser is sent.
 * The plant is the time master (lockstep): the 10 kHz timer is not armed.
 *
 * At the end (STOP, or no frame for --timeout seconds) it prints one JSON line with its
 * counters. Exit 0; 2 on a usage or socket error; 3 if the firmware refused its calibration,
 * its schedule or its laser tables.
 *
 * Host code: POSIX and Linux headers, not firmware (no MISRA claim); C99, warnings as
 * errors, as every file of the project's C. The command line and the socket:
 * porpoise_ecu_node_io.c; the status frames' payloads: porpoise_ecu_node_frames.c.
 */
#define _DEFAULT_SOURCE 1

#include <errno.h>
#include <linux/can.h>
#include <stdint.h>
#include <stdio.h>
#include <unistd.h>

#include "porpoise_can_ids.h"
#include "porpoise_calibration.h"
#include "porpoise_ecu.h"
#include "porpoise_ecu_node_frames.h"
#include "porpoise_ecu_node_io.h"
#include "porpoise_fixed.h"
#include "porpoise_laser_firmware.h"
#include "porpoise_schedule.h"

enum { STATUS_EVERY = 100 };

typedef struct {
    int fd;
    porpoise_ecu_t ecu;
    porpoise_e2e_rx_t control_rx;
    int active;
    int scheduled;
    int laser;             /* 1: the laser firmware (--laser) */
    porpoise_ecu_laser_t laser_side;
    uint32_t cycles;
    uint32_t frames_received;
    uint32_t ignored;
    uint32_t run_controls;
    uint32_t run_control_rejected;
    uint32_t unknown_id;
    uint32_t speed_frames; /* valid VehicleSpeed frames given to the speed input in a run */
    uint32_t laser_frames; /* valid LaserHeight frames taken as the newest reading in a run */
    int status_each_frame;
} node_t;

static void put_le(uint8_t *out, uint64_t value, uint32_t bytes)
{
    for (uint32_t i = 0u; i < bytes; i++) {
        out[i] = (uint8_t)((value >> (8u * i)) & 0xFFu);
    }
}

/* The identity on the wire: the hash32 of the table the controller runs (the schedule's
 * tables carry the schedule's). */
static uint32_t identity(const node_t *n)
{
    return n->ecu.ctrl.cal->hash32;
}

static int send_calibration_id(const node_t *n)
{
    uint8_t d[PORPOISE_CALIBRATION_ID_DLC];
    put_le(d, identity(n), 4u);
    d[4] = PORPOISE_DBC_MAJOR;
    d[5] = PORPOISE_DBC_MINOR;
    d[6] = PORPOISE_DBC_PATCH;
    return porpoise_node_send(n->fd, PORPOISE_ID_CALIBRATION_ID, d, PORPOISE_CALIBRATION_ID_DLC);
}

/* EcuStatus, then a scheduled node's EcuSpeed and a laser node's EcuLaser
 * (porpoise_ecu_node_frames.c); the saturation flag is cleared. */
static int send_status(node_t *n)
{
    uint8_t d[PORPOISE_ECU_STATUS_DLC];
    porpoise_node_status_payload(&n->ecu, n->active, n->unknown_id, d);
    n->ecu.saturated = 0u;
    if (porpoise_node_send(n->fd, PORPOISE_ID_ECU_STATUS, d, PORPOISE_ECU_STATUS_DLC) != 0) {
        return -1;
    }
    if (n->scheduled != 0) {
        porpoise_node_speed_payload(&n->ecu, d);
        if (porpoise_node_send(n->fd, PORPOISE_ID_ECU_SPEED, d, PORPOISE_ECU_SPEED_DLC) != 0) {
            return -1;
        }
    }
    if (n->laser != 0) {
        porpoise_node_laser_payload(&n->ecu, d);
        return porpoise_node_send(n->fd, PORPOISE_ID_ECU_LASER, d, PORPOISE_ECU_LASER_DLC);
    }
    return 0;
}

static void count_refused(node_t *n, porpoise_rx_code_t code)
{
    porpoise_rejection_t which = PORPOISE_REJ_WRONG_SEQUENCE;
    if (code == PORPOISE_RX_BAD_DLC) {
        which = PORPOISE_REJ_BAD_DLC;
    } else if (code == PORPOISE_RX_BAD_CRC) {
        which = PORPOISE_REJ_BAD_CRC;
    } else {
        /* repeated or out of sequence */
    }
    n->ecu.rejected[which] = porpoise_count_up(n->ecu.rejected[which]);
}

/* 1: STOP ended the run (the node is to stop); 0: go on; -1: a write failed. */
static int on_run_control(node_t *n, const uint8_t *data, uint32_t len)
{
    porpoise_rx_code_t code = porpoise_check_loop_frame(
        &n->control_rx, PORPOISE_RUN_CONTROL_DATA_ID, PORPOISE_RUN_CONTROL_MAX_DELTA,
        PORPOISE_RUN_CONTROL_DLC, data, len);
    uint32_t command = (code <= PORPOISE_RX_OK_SOME_LOST) ? (uint32_t)(data[2] & 0x0Fu) : 0xFFu;
    if (command > PORPOISE_CMD_RESET) {
        n->run_control_rejected = porpoise_count_up(n->run_control_rejected);
        return 0;
    }
    n->run_controls = porpoise_count_up(n->run_controls);
    if ((command == PORPOISE_CMD_START) || (command == PORPOISE_CMD_RESET)) {
        porpoise_ecu_reset(&n->ecu);
        n->active = 1;
        return (send_calibration_id(n) == 0) ? 0 : -1;
    }
    if (command == PORPOISE_CMD_STOP) {
        n->active = 0;
        return (send_status(n) == 0) ? 1 : -1; /* the last status: no 10 ms tick */
    }
    return 0; /* NOP */
}

static int on_sensor(node_t *n, const uint8_t *data, uint32_t len)
{
    uint8_t out[PORPOISE_ACTUATOR_DLC];
    porpoise_rx_code_t code;
    if (n->active == 0) {
        code = porpoise_check_loop_frame(&n->ecu.rx, n->ecu.cfg.sensor_data_id,
                                         n->ecu.cfg.max_delta_counter, PORPOISE_SENSOR_DLC,
                                         data, len);
        if (code <= PORPOISE_RX_OK_SOME_LOST) {
            n->ignored = porpoise_count_up(n->ignored); /* a valid frame outside a run */
        } else {
            count_refused(n, code);
        }
        return 0;
    }
    code = porpoise_ecu_on_sensor_frame(&n->ecu, data, len, out);
    if (code > PORPOISE_RX_OK_SOME_LOST) {
        return (n->status_each_frame != 0) ? send_status(n) : 0; /* counted by the path */
    }
    if (porpoise_node_send(n->fd, PORPOISE_ID_ACTUATOR_CMD, out, PORPOISE_ACTUATOR_DLC) != 0) {
        return -1;
    }
    n->cycles = porpoise_count_up(n->cycles);
    if ((n->cycles % STATUS_EVERY) == 0u) { /* the 10 ms task */
        porpoise_ecu_on_status_tick(&n->ecu);
        return send_status(n);
    }
    return (n->status_each_frame != 0) ? send_status(n) : 0;
}

/* VehicleSpeed: ignored unchecked by an unscheduled node (another node's frame, as the
 * acceptance has it); checked by a scheduled one, in a run given to the speed input. */
static void on_speed(node_t *n, const uint8_t *data, uint32_t len)
{
    porpoise_rx_code_t code;
    if (n->scheduled == 0) {
        n->ignored = porpoise_count_up(n->ignored);
        return;
    }
    code = porpoise_ecu_on_speed_frame(&n->ecu, data, len, (n->active != 0) ? 1 : 0);
    if (code <= PORPOISE_RX_OK_SOME_LOST) {
        if (n->active != 0) {
            n->speed_frames = porpoise_count_up(n->speed_frames);
        } else {
            n->ignored = porpoise_count_up(n->ignored); /* a valid frame outside a run */
        }
    } /* a refused one: counted by porpoise_ecu_on_speed_frame */
}

/* LaserHeight: ignored unchecked by a node without the laser (another node's frame, as the
 * acceptance has it); checked by a laser node, in a run the newest reading. */
static void on_laser(node_t *n, const uint8_t *data, uint32_t len)
{
    porpoise_rx_code_t code;
    if (n->laser == 0) {
        n->ignored = porpoise_count_up(n->ignored);
        return;
    }
    code = porpoise_ecu_on_laser_frame(&n->ecu, data, len, (n->active != 0) ? 1 : 0);
    if (code <= PORPOISE_RX_OK_SOME_LOST) {
        if (n->active != 0) {
            n->laser_frames = porpoise_count_up(n->laser_frames);
        } else {
            n->ignored = porpoise_count_up(n->ignored); /* a valid frame outside a run */
        }
    } /* a refused one: counted by porpoise_ecu_on_laser_frame */
}

static int known_id(uint32_t id)
{
    return (id == PORPOISE_ID_ACTUATOR_CMD) || (id == PORPOISE_ID_SENSOR_DATA)
           || (id == PORPOISE_ID_VEHICLE_SPEED) || (id == PORPOISE_ID_RUN_CONTROL)
           || (id == PORPOISE_ID_ECU_STATUS) || (id == PORPOISE_ID_ECU_SPEED)
           || (id == PORPOISE_ID_ECU_LASER) || (id == PORPOISE_ID_LASER_HEIGHT)
           || (id == PORPOISE_ID_PLANT_TRUTH)
           || (id == PORPOISE_ID_CALIBRATION_ID);
}

/* One received frame of `size` bytes (16: classical, 72: CAN FD), as the acceptance screens. */
static int on_frame(node_t *n, const uint8_t *f, ssize_t size)
{
    uint32_t can_id = (uint32_t)f[0] | ((uint32_t)f[1] << 8) | ((uint32_t)f[2] << 16)
                      | ((uint32_t)f[3] << 24);
    uint32_t id = can_id & CAN_SFF_MASK;
    uint32_t len = f[4];
    n->frames_received = porpoise_count_up(n->frames_received);
    if ((can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG)) != 0u) {
        n->ignored = porpoise_count_up(n->ignored); /* error, remote */
        return 0;
    }
    if ((can_id & CAN_EFF_FLAG) != 0u) {
        n->unknown_id = porpoise_count_up(n->unknown_id); /* 29-bit: not the DBC's */
        return 0;
    }
    if (size == PORPOISE_NODE_FD_FRAME_BYTES) {
        n->ignored = porpoise_count_up(n->ignored); /* CAN FD: this is a classical node */
        return 0;
    }
    if (id == PORPOISE_ID_SENSOR_DATA) {
        return on_sensor(n, &f[8], len);
    }
    if (id == PORPOISE_ID_RUN_CONTROL) {
        return on_run_control(n, &f[8], len);
    }
    if (id == PORPOISE_ID_VEHICLE_SPEED) {
        on_speed(n, &f[8], len);
    } else if (id == PORPOISE_ID_LASER_HEIGHT) {
        on_laser(n, &f[8], len);
    } else if (known_id(id) != 0) {
        n->ignored = porpoise_count_up(n->ignored); /* a frame of another node */
    } else {
        n->unknown_id = porpoise_count_up(n->unknown_id);
    }
    return 0;
}

static void report(const node_t *n)
{
    const porpoise_ecu_t *e = &n->ecu;
    printf("{\"impl\": \"c\", \"cycles\": %u, \"commands_sent\": %u, \"frames_received\": %u, "
           "\"ignored\": %u, \"run_controls\": %u, \"run_control_rejected\": %u, "
           "\"rejected_frames\": {\"unknown_id\": %u, \"bad_dlc\": %u, \"bad_crc\": %u, "
           "\"wrong_sequence\": %u}, \"calibration_hash32\": \"%08x\", \"state\": %u, "
           "\"fault_count\": %u, \"scheduled\": %s, \"speed_frames\": %u, \"laser\": %s, "
           "\"laser_frames\": %u",
           n->cycles, n->cycles, n->frames_received, n->ignored, n->run_controls,
           n->run_control_rejected, n->unknown_id, e->rejected[PORPOISE_REJ_BAD_DLC],
           e->rejected[PORPOISE_REJ_BAD_CRC], e->rejected[PORPOISE_REJ_WRONG_SEQUENCE],
           (unsigned)identity(n), (unsigned)e->sup.state, e->sup.fault_count,
           (n->scheduled != 0) ? "true" : "false", n->speed_frames,
           (n->laser != 0) ? "true" : "false", n->laser_frames);
    if (n->scheduled != 0) {
        printf(", \"speed\": {\"held\": %u, \"stale\": %u, \"timeouts\": %u, "
               "\"implausible\": %u}",
               (unsigned)e->speed.held, (unsigned)e->speed.stale, e->speed.timeouts,
               e->speed.implausible);
    }
    if (n->laser != 0) {
        const porpoise_ecu_laser_t *L = e->laser;
        printf(", \"laser_report\": {\"degraded\": %u, \"degradations\": %u, "
               "\"refused\": %llu, \"stuck\": %u, \"invalid\": %u, \"since_valid\": %u, "
               "\"rejected\": {\"bad_dlc\": %u, \"bad_crc\": %u, \"wrong_sequence\": %u}}",
               (unsigned)L->path.degraded, L->degradations,
               (unsigned long long)porpoise_node_laser_refused(e),
               L->path.diag[PORPOISE_LASER_DIAG_STUCK], L->invalid, L->path.since_valid,
               L->rejected[PORPOISE_REJ_BAD_DLC], L->rejected[PORPOISE_REJ_BAD_CRC],
               L->rejected[PORPOISE_REJ_WRONG_SEQUENCE]);
    }
    printf("}\n");
}

/* Frames until STOP or the idle timeout (o's, blocking or busy-polling): 0, or 2 on a
 * socket error. */
static int serve(node_t *n, const porpoise_node_options_t *o)
{
    uint8_t f[PORPOISE_NODE_FD_FRAME_BYTES];
    for (;;) {
        ssize_t got = porpoise_node_read(n->fd, f, sizeof f, o);
        int r;
        if (got < 0) {
            if ((errno == EAGAIN) || (errno == EWOULDBLOCK)) {
                return 0; /* idle: no frame within the timeout */
            }
            if (errno == EINTR) {
                continue;
            }
            perror("porpoise_ecu_node: read");
            return 2;
        }
        if (got == 0) {
            return 0; /* the socket was shut down (only a test's socket pair does that) */
        }
        if ((got != PORPOISE_NODE_FRAME_BYTES) && (got != PORPOISE_NODE_FD_FRAME_BYTES)) {
            continue; /* not a CAN frame: nothing the kernel hands a CAN socket */
        }
        r = on_frame(n, f, got);
        if (r < 0) {
            perror("porpoise_ecu_node: write");
            return 2;
        }
        if (r > 0) {
            return 0; /* STOP */
        }
    }
}

int main(int argc, char **argv)
{
    static node_t n;
    static const porpoise_sup_limits_t lim = PORPOISE_SUP_LIMITS_DEFAULT;
    static const porpoise_ecu_config_t cfg = PORPOISE_ECU_CONFIG_DEFAULT;
    porpoise_node_options_t o;
    int rc;
    if (porpoise_node_parse(argc, argv, &o) != 0) {
        return 2;
    }
    n.scheduled = o.schedule;
    n.laser = o.laser;
    if ((o.laser != 0)
        && (porpoise_ecu_init_laser(&n.ecu, &n.laser_side, &porpoise_laser_calibration,
                                    &porpoise_laser_table, &lim, &cfg) != PORPOISE_OK)) {
        fprintf(stderr, "porpoise_ecu_node: the firmware refused its laser tables\n");
        return 3;
    }
    if ((o.schedule != 0)
        && (porpoise_ecu_init_scheduled(&n.ecu, &porpoise_schedule, &lim, &cfg) != PORPOISE_OK)) {
        fprintf(stderr, "porpoise_ecu_node: the firmware refused its speed schedule\n");
        return 3;
    }
    if ((o.schedule == 0) && (o.laser == 0)
        && (porpoise_ecu_init(&n.ecu, &porpoise_calibration, &lim, &cfg) != PORPOISE_OK)) {
        fprintf(stderr, "porpoise_ecu_node: the firmware refused its calibration\n");
        return 3;
    }
    porpoise_e2e_rx_init(&n.control_rx, PORPOISE_E2E_DEFAULT_MAX_NO_NEW_OR_REPEATED_DATA,
                         PORPOISE_E2E_DEFAULT_SYNC_COUNTER_INIT);
    n.status_each_frame = o.status_each_frame;
    n.fd = porpoise_node_open(&o);
    if (n.fd < 0) {
        return 2;
    }
    fprintf(stderr, "  .. ecu (C): ready on %s%s\n", (o.channel != NULL) ? o.channel : "a socket",
            (o.schedule != 0) ? ", on the speed schedule"
                              : ((o.laser != 0) ? ", with the laser" : ""));
    rc = serve(&n, &o);
    report(&n);
    (void)close(n.fd);
    return rc;
}
