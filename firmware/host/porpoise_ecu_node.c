/*
 * porpoise_ecu_node: the C firmware as an ECU on raw SocketCAN, no Python
 * (`porpoise ecu --impl c`, `make hil ECU=c`).
 *
 *   porpoise_ecu_node CHANNEL [--timeout S] [--ready-file PATH] [--rcvbuf BYTES]
 *                     [--status-each-frame]
 *   porpoise_ecu_node --fd N [--timeout S] ...     (a socket already open: the host tests)
 *
 * It speaks the protocol of the Python ECU node (hil/nodes/ecu.py), frame for frame:
 *   - RunControl: DLC and E2E Profile 1 check on its own receiver (any counter jump), the
 *     command value; START and RESET reset the firmware (porpoise_ecu_reset) and announce
 *     the calibration (CalibrationId: PORPOISE_CAL_HASH32 and the DBC's version), STOP ends
 *     the run with a last EcuStatus and the process; a refused one is counted and ignored;
 *   - SensorData during a run: porpoise_ecu_on_sensor_frame (the receive interrupt's work),
 *     the ActuatorCmd answer, an EcuStatus every 100 answered frames (with
 *     --status-each-frame: after every SensorData frame of the run, answered or refused, so
 *     that the fault harness, hil/faults/external_ecu.py, knows the frame handled and the
 *     state it left); outside a run it is checked on the same receiver and ignored;
 *   - as the acceptance (hil/frames/acceptance.py) screens: error, remote and CAN FD frames
 *     and the DBC's frames of other nodes are ignored; a 29-bit identifier or one not in the
 *     DBC is counted in EcuStatus_RejUnknownId.
 * The plant is the time master (lockstep): the 10 kHz timer is not armed.
 *
 * At the end (STOP, or no frame for --timeout seconds) it prints one JSON line with its
 * counters. Exit 0; 2 on a usage or socket error; 3 if the firmware refused its calibration.
 *
 * Host code: POSIX and Linux headers, not firmware (no MISRA claim); C99, warnings as
 * errors, as every file of the project's C.
 */
#define _DEFAULT_SOURCE 1

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "porpoise_can_ids.h"
#include "porpoise_ecu.h"
#include "porpoise_fixed.h"
#include "porpoise_calibration.h"

enum { FRAME_BYTES = 16, FD_FRAME_BYTES = 72, STATUS_EVERY = 100 };

#define DEFAULT_RCVBUF (21100 * 1024) /* 1 s of the loop's frames (hil/run/logger.py) */

typedef struct {
    int fd;
    porpoise_ecu_t ecu;
    porpoise_e2e_rx_t control_rx;
    int active;
    uint32_t cycles;
    uint32_t frames_received;
    uint32_t ignored;
    uint32_t run_controls;
    uint32_t run_control_rejected;
    uint32_t unknown_id;
    int status_each_frame;
} node_t;

static int send_frame(const node_t *n, uint32_t id, const uint8_t *data, uint8_t len)
{
    uint8_t f[FRAME_BYTES];
    memset(f, 0, sizeof f);
    f[0] = (uint8_t)(id & 0xFFu);
    f[1] = (uint8_t)((id >> 8) & 0xFFu);
    f[4] = len;
    f[7] = len; /* len8_dlc, as python-can packs a classical frame */
    memcpy(&f[8], data, len);
    return (write(n->fd, f, sizeof f) == (ssize_t)sizeof f) ? 0 : -1;
}

static void put_le(uint8_t *out, uint64_t value, uint32_t bytes)
{
    for (uint32_t i = 0u; i < bytes; i++) {
        out[i] = (uint8_t)((value >> (8u * i)) & 0xFFu);
    }
}

static int send_calibration_id(const node_t *n)
{
    uint8_t d[PORPOISE_CALIBRATION_ID_DLC];
    put_le(d, PORPOISE_CAL_HASH32, 4u);
    d[4] = PORPOISE_DBC_MAJOR;
    d[5] = PORPOISE_DBC_MINOR;
    d[6] = PORPOISE_DBC_PATCH;
    return send_frame(n, PORPOISE_ID_CALIBRATION_ID, d, PORPOISE_CALIBRATION_ID_DLC);
}

/* EcuStatus: the 12-bit counters wrap (the DBC's rule), the state is INIT outside a run. */
static int send_status(node_t *n)
{
    const porpoise_ecu_t *e = &n->ecu;
    uint64_t state = (n->active != 0) ? (uint64_t)e->sup.state : 0u;
    uint64_t v = state | ((uint64_t)e->saturated << 4) | ((uint64_t)(e->sup.last_fault & 7u) << 5)
                 | ((uint64_t)(e->rejected[PORPOISE_REJ_BAD_CRC] % 4096u) << 8)
                 | ((uint64_t)(e->rejected[PORPOISE_REJ_BAD_DLC] % 4096u) << 20)
                 | ((uint64_t)(n->unknown_id % 4096u) << 32)
                 | ((uint64_t)(e->rejected[PORPOISE_REJ_WRONG_SEQUENCE] % 4096u) << 44)
                 | ((uint64_t)(e->sup.fault_count % 256u) << 56);
    uint8_t d[PORPOISE_ECU_STATUS_DLC];
    put_le(d, v, PORPOISE_ECU_STATUS_DLC);
    n->ecu.saturated = 0u;
    return send_frame(n, PORPOISE_ID_ECU_STATUS, d, PORPOISE_ECU_STATUS_DLC);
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
        return (send_status(n) == 0) ? 1 : -1;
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
    if (send_frame(n, PORPOISE_ID_ACTUATOR_CMD, out, PORPOISE_ACTUATOR_DLC) != 0) {
        return -1;
    }
    n->cycles = porpoise_count_up(n->cycles);
    return ((n->status_each_frame != 0) || ((n->cycles % STATUS_EVERY) == 0u)) ? send_status(n)
                                                                                : 0;
}

static int known_id(uint32_t id)
{
    return (id == PORPOISE_ID_ACTUATOR_CMD) || (id == PORPOISE_ID_SENSOR_DATA)
           || (id == PORPOISE_ID_RUN_CONTROL) || (id == PORPOISE_ID_ECU_STATUS)
           || (id == PORPOISE_ID_PLANT_TRUTH) || (id == PORPOISE_ID_CALIBRATION_ID);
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
    if (size == FD_FRAME_BYTES) {
        n->ignored = porpoise_count_up(n->ignored); /* CAN FD: this is a classical node */
        return 0;
    }
    if (id == PORPOISE_ID_SENSOR_DATA) {
        return on_sensor(n, &f[8], len);
    }
    if (id == PORPOISE_ID_RUN_CONTROL) {
        return on_run_control(n, &f[8], len);
    }
    if (known_id(id) != 0) {
        n->ignored = porpoise_count_up(n->ignored); /* a frame of another node */
    } else {
        n->unknown_id = porpoise_count_up(n->unknown_id);
    }
    return 0;
}

static int open_channel(const char *channel, int rcvbuf)
{
    struct sockaddr_can addr;
    struct ifreq ifr;
    can_err_mask_t errors = CAN_ERR_MASK;
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("porpoise_ecu_node: socket(PF_CAN)");
        return -1;
    }
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, channel, IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        fprintf(stderr, "porpoise_ecu_node: no CAN interface %s: %s\n", channel, strerror(errno));
        (void)close(s);
        return -1;
    }
    /* as python-can's bus: error frames received; the buffer as the Python ECU's */
    (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, (socklen_t)sizeof errors);
    if (setsockopt(s, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, (socklen_t)sizeof rcvbuf) != 0) {
        (void)setsockopt(s, SOL_SOCKET, SO_RCVBUF, &rcvbuf, (socklen_t)sizeof rcvbuf);
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, (socklen_t)sizeof addr) < 0) {
        perror("porpoise_ecu_node: bind");
        (void)close(s);
        return -1;
    }
    return s;
}

static void report(const node_t *n)
{
    const porpoise_ecu_t *e = &n->ecu;
    printf("{\"impl\": \"c\", \"cycles\": %u, \"commands_sent\": %u, \"frames_received\": %u, "
           "\"ignored\": %u, \"run_controls\": %u, \"run_control_rejected\": %u, "
           "\"rejected_frames\": {\"unknown_id\": %u, \"bad_dlc\": %u, \"bad_crc\": %u, "
           "\"wrong_sequence\": %u}, \"calibration_hash32\": \"%08x\", \"state\": %u, "
           "\"fault_count\": %u}\n",
           n->cycles, n->cycles, n->frames_received, n->ignored, n->run_controls,
           n->run_control_rejected, n->unknown_id, e->rejected[PORPOISE_REJ_BAD_DLC],
           e->rejected[PORPOISE_REJ_BAD_CRC], e->rejected[PORPOISE_REJ_WRONG_SEQUENCE],
           (unsigned)PORPOISE_CAL_HASH32, (unsigned)e->sup.state, e->sup.fault_count);
}

/* Frames until STOP or the idle timeout: 0, or 2 on a socket error. */
static int serve(node_t *n)
{
    uint8_t f[FD_FRAME_BYTES];
    for (;;) {
        ssize_t got = read(n->fd, f, sizeof f);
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
        if ((got != FRAME_BYTES) && (got != FD_FRAME_BYTES)) {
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

typedef struct {
    const char *channel;
    const char *ready_file;
    int fd;
    double timeout_s;
    int rcvbuf;
    int status_each_frame;
} options_t;

static int parse(int argc, char **argv, options_t *o)
{
    o->channel = NULL;
    o->ready_file = NULL;
    o->fd = -1;
    o->timeout_s = 60.0;
    o->rcvbuf = DEFAULT_RCVBUF;
    o->status_each_frame = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        if ((strcmp(a, "--timeout") == 0) && (v != NULL)) {
            o->timeout_s = strtod(v, NULL);
            i++;
        } else if ((strcmp(a, "--ready-file") == 0) && (v != NULL)) {
            o->ready_file = v;
            i++;
        } else if ((strcmp(a, "--fd") == 0) && (v != NULL)) {
            o->fd = (int)strtol(v, NULL, 10);
            i++;
        } else if ((strcmp(a, "--rcvbuf") == 0) && (v != NULL)) {
            o->rcvbuf = (int)strtol(v, NULL, 10);
            i++;
        } else if (strcmp(a, "--status-each-frame") == 0) {
            o->status_each_frame = 1;
        } else if ((a[0] != '-') && (o->channel == NULL)) {
            o->channel = a;
        } else {
            fprintf(stderr, "porpoise_ecu_node: unexpected argument %s\n", a);
            return -1;
        }
    }
    if (((o->channel == NULL) == (o->fd < 0)) || !(o->timeout_s > 0.0)) {
        fprintf(stderr, "usage: porpoise_ecu_node CHANNEL|--fd N [--timeout S > 0] "
                        "[--ready-file PATH] [--rcvbuf BYTES] [--status-each-frame]\n");
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static node_t n;
    static const porpoise_sup_limits_t lim = PORPOISE_SUP_LIMITS_DEFAULT;
    static const porpoise_ecu_config_t cfg = PORPOISE_ECU_CONFIG_DEFAULT;
    options_t o;
    struct timeval tv;
    int rc;
    if (parse(argc, argv, &o) != 0) {
        return 2;
    }
    if (porpoise_ecu_init(&n.ecu, &porpoise_calibration, &lim, &cfg) != PORPOISE_OK) {
        fprintf(stderr, "porpoise_ecu_node: the firmware refused its calibration\n");
        return 3;
    }
    porpoise_e2e_rx_init(&n.control_rx, PORPOISE_E2E_DEFAULT_MAX_NO_NEW_OR_REPEATED_DATA,
                         PORPOISE_E2E_DEFAULT_SYNC_COUNTER_INIT);
    n.status_each_frame = o.status_each_frame;
    n.fd = (o.fd >= 0) ? o.fd : open_channel(o.channel, o.rcvbuf);
    if (n.fd < 0) {
        return 2;
    }
    tv.tv_sec = (time_t)o.timeout_s;
    tv.tv_usec = (suseconds_t)((o.timeout_s - (double)tv.tv_sec) * 1e6);
    (void)setsockopt(n.fd, SOL_SOCKET, SO_RCVTIMEO, &tv, (socklen_t)sizeof tv);
    if (o.ready_file != NULL) {
        FILE *ready = fopen(o.ready_file, "w");
        if (ready == NULL) {
            fprintf(stderr, "porpoise_ecu_node: cannot write %s\n", o.ready_file);
            return 2;
        }
        (void)fprintf(ready, "ready\n");
        (void)fclose(ready);
    }
    fprintf(stderr, "  .. ecu (C): ready on %s\n", (o.channel != NULL) ? o.channel : "a socket");
    rc = serve(&n);
    report(&n);
    (void)close(n.fd);
    return rc;
}
