/*
 * porpoise_ecu_node's command line, socket and frame writes (porpoise_ecu_node_io.h).
 *
 * Host code: POSIX and Linux headers, not firmware (no MISRA claim); C99, warnings as
 * errors, as every file of the project's C.
 */
#define _DEFAULT_SOURCE 1

#include "porpoise_ecu_node_io.h"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#define DEFAULT_RCVBUF (21100 * 1024) /* 1 s of the loop's frames (hil/logger/logger.py) */

/* One classical frame to fd, as the kernel's struct can_frame: 0, or -1 if the write failed. */
int porpoise_node_send(int fd, uint32_t id, const uint8_t *data, uint8_t len)
{
    uint8_t f[PORPOISE_NODE_FRAME_BYTES];
    memset(f, 0, sizeof f);
    f[0] = (uint8_t)(id & 0xFFu);
    f[1] = (uint8_t)((id >> 8) & 0xFFu);
    f[4] = len;
    f[7] = len; /* len8_dlc, as python-can packs a classical frame */
    memcpy(&f[8], data, len);
    return (write(fd, f, sizeof f) == (ssize_t)sizeof f) ? 0 : -1;
}

/* CLOCK_MONOTONIC in nanoseconds. */
static int64_t now_ns(void)
{
    struct timespec t;
    (void)clock_gettime(CLOCK_MONOTONIC, &t);
    return ((int64_t)t.tv_sec * 1000000000) + (int64_t)t.tv_nsec;
}

/* The next datagram of fd into frame (at most size bytes), as read() returns it; -1 with
 * errno EAGAIN when no frame came within o's idle timeout. With o->busy_poll the socket is
 * polled (recv with MSG_DONTWAIT) until a frame, an error or the timeout: no wake-up stands
 * between a frame's arrival and its answer, and one CPU stays busy (as the model ECU's
 * --busy-poll, hil/frames/wire_clock.py); without it, a blocking read under SO_RCVTIMEO. */
ssize_t porpoise_node_read(int fd, uint8_t *frame, size_t size, const porpoise_node_options_t *o)
{
    int64_t deadline;
    if (o->busy_poll == 0) {
        return read(fd, frame, size);
    }
    deadline = now_ns() + (int64_t)(o->timeout_s * 1e9);
    for (;;) {
        ssize_t got = recv(fd, frame, size, MSG_DONTWAIT);
        if ((got >= 0) || ((errno != EAGAIN) && (errno != EWOULDBLOCK))) {
            return got;
        }
        if (now_ns() >= deadline) {
            errno = EAGAIN;
            return -1;
        }
    }
}

/* The options of argv into o: 0, or -1 (with the usage on stderr). */
int porpoise_node_parse(int argc, char **argv, porpoise_node_options_t *o)
{
    o->channel = NULL;
    o->ready_file = NULL;
    o->fd = -1;
    o->timeout_s = 60.0;
    o->rcvbuf = DEFAULT_RCVBUF;
    o->status_each_frame = 0;
    o->schedule = 0;
    o->laser = 0;
    o->busy_poll = 0;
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
        } else if (strcmp(a, "--schedule") == 0) {
            o->schedule = 1;
        } else if (strcmp(a, "--laser") == 0) {
            o->laser = 1;
        } else if (strcmp(a, "--busy-poll") == 0) {
            o->busy_poll = 1;
        } else if ((a[0] != '-') && (o->channel == NULL)) {
            o->channel = a;
        } else {
            fprintf(stderr, "porpoise_ecu_node: unexpected argument %s\n", a);
            return -1;
        }
    }
    if (((o->channel == NULL) == (o->fd < 0)) || !(o->timeout_s > 0.0)
        || ((o->schedule != 0) && (o->laser != 0))) {
        fprintf(stderr, "usage: porpoise_ecu_node CHANNEL|--fd N [--timeout S > 0] "
                        "[--ready-file PATH] [--rcvbuf BYTES] [--status-each-frame] "
                        "[--schedule | --laser] [--busy-poll]\n");
        return -1;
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

/* The node's socket (o's fd, or the channel opened), its idle timeout set and the ready
 * file written: the descriptor, or -1 (with the reason on stderr). */
int porpoise_node_open(const porpoise_node_options_t *o)
{
    struct timeval tv;
    int fd = (o->fd >= 0) ? o->fd : open_channel(o->channel, o->rcvbuf);
    if (fd < 0) {
        return -1;
    }
    tv.tv_sec = (time_t)o->timeout_s;
    tv.tv_usec = (suseconds_t)((o->timeout_s - (double)tv.tv_sec) * 1e6);
    (void)setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, (socklen_t)sizeof tv);
    if (o->ready_file != NULL) {
        FILE *ready = fopen(o->ready_file, "w");
        if (ready == NULL) {
            fprintf(stderr, "porpoise_ecu_node: cannot write %s\n", o->ready_file);
            return -1;
        }
        (void)fprintf(ready, "ready\n");
        (void)fclose(ready);
    }
    return fd;
}
