/*
 * porpoise_pingpong: the bus's own limit, request/answer round trips of classical CAN frames
 * between two processes on raw AF_CAN sockets (the reference `porpoise bench` measures the
 * HIL loop against).
 *
 *   porpoise_pingpong CHANNEL COUNT
 *
 * Opens two CAN_RAW sockets on CHANNEL (the initiator receives only the answer's identifier,
 * the responder only the request's), forks: the child answers every request, the parent
 * sends COUNT requests of 8 bytes and waits for each answer, checking identifier, length
 * and payload (the answer is the request reversed and XORed with 0xA5, so an echo fails).
 * Prints one JSON line: round_trips, seconds, round_trips_per_s, median_us, p99_us.
 * Exit 0 on success, 1 on a wrong or missing answer, 2 on a usage or socket error.
 *
 * Host tool: POSIX and Linux headers, not firmware (no MISRA claim); C99, warnings as errors.
 */
#define _DEFAULT_SOURCE 1

#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

enum { REQ_ID = 0x100, RSP_ID = 0x200, STOP_ID = 0x1FF, TIMEOUT_MS = 5000, MAX_COUNT = 1000000 };

static int open_socket(const char *channel, canid_t rx_id_a, canid_t rx_id_b)
{
    struct sockaddr_can addr;
    struct ifreq ifr;
    struct can_filter filters[2];
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("porpoise_pingpong: socket(PF_CAN)");
        return -1;
    }
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, channel, IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        fprintf(stderr, "porpoise_pingpong: no CAN interface %s: %s\n", channel, strerror(errno));
        (void)close(s);
        return -1;
    }
    filters[0].can_id = rx_id_a;
    filters[0].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    filters[1].can_id = rx_id_b;
    filters[1].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, filters, (socklen_t)sizeof filters);
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, (socklen_t)sizeof addr) < 0) {
        perror("porpoise_pingpong: bind");
        (void)close(s);
        return -1;
    }
    return s;
}

static void request_payload(uint32_t i, uint8_t out[8])
{
    for (uint32_t k = 0U; k < 4U; k++) {
        out[k] = (uint8_t)((i >> (8U * (3U - k))) & 0xFFU);
        out[4U + k] = (uint8_t)((i * 37U + 11U * k) & 0xFFU);
    }
}

static void answer_payload(const uint8_t req[8], uint8_t out[8])
{
    for (uint32_t k = 0U; k < 8U; k++) {
        out[k] = (uint8_t)(req[7U - k] ^ 0xA5U);
    }
}

/* 1: a frame read; 0: none within TIMEOUT_MS; -1: an error. */
static int read_frame(int s, struct can_frame *f)
{
    struct pollfd p = {.fd = s, .events = POLLIN, .revents = 0};
    int ready = poll(&p, 1, TIMEOUT_MS);
    if (ready <= 0) {
        return ready;
    }
    return (read(s, f, sizeof *f) == (ssize_t)sizeof *f) ? 1 : -1;
}

static int send_frame(int s, canid_t id, const uint8_t *data, uint8_t len)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = len;
    if (len > 0U) {
        memcpy(f.data, data, len);
    }
    return (write(s, &f, sizeof f) == (ssize_t)sizeof f) ? 0 : -1;
}

static int respond(int s)
{
    struct can_frame f;
    uint8_t answer[8];
    for (;;) {
        if (read_frame(s, &f) != 1) {
            fprintf(stderr, "porpoise_pingpong: responder got no request\n");
            return 1;
        }
        if (f.can_id == STOP_ID) {
            return 0;
        }
        answer_payload(f.data, answer);
        if (send_frame(s, RSP_ID, answer, 8U) != 0) {
            perror("porpoise_pingpong: responder write");
            return 1;
        }
    }
}

static double seconds_between(const struct timespec *a, const struct timespec *b)
{
    return (double)(b->tv_sec - a->tv_sec) + 1e-9 * (double)(b->tv_nsec - a->tv_nsec);
}

static int compare_double(const void *a, const void *b)
{
    double x = *(const double *)a;
    double y = *(const double *)b;
    return (x > y) - (x < y);
}

static int initiate(int s, uint32_t count, double *lat_us)
{
    struct can_frame f;
    uint8_t req[8];
    uint8_t want[8];
    struct timespec t0;
    struct timespec t1;
    for (uint32_t i = 0U; i < count; i++) {
        request_payload(i, req);
        answer_payload(req, want);
        (void)clock_gettime(CLOCK_MONOTONIC, &t0);
        if (send_frame(s, REQ_ID, req, 8U) != 0) {
            perror("porpoise_pingpong: write");
            return 1;
        }
        if (read_frame(s, &f) != 1) {
            fprintf(stderr, "porpoise_pingpong: no answer to request %u\n", i);
            return 1;
        }
        (void)clock_gettime(CLOCK_MONOTONIC, &t1);
        if (f.can_id != RSP_ID || f.can_dlc != 8U || memcmp(f.data, want, 8U) != 0) {
            fprintf(stderr, "porpoise_pingpong: wrong answer to request %u (id 0x%X, %u bytes)\n",
                    i, f.can_id, f.can_dlc);
            return 1;
        }
        lat_us[i] = 1e6 * seconds_between(&t0, &t1);
    }
    return 0;
}

/* Fork the responder, time the round trips, print the JSON line: the exit code. */
static int measure(int mine, int theirs, uint32_t count, double *lat_us)
{
    pid_t child = fork();
    if (child < 0) {
        perror("porpoise_pingpong: fork");
        return 2;
    }
    if (child == 0) {
        _exit(respond(theirs));
    }
    struct timespec start;
    struct timespec stop;
    (void)clock_gettime(CLOCK_MONOTONIC, &start);
    int failed = initiate(mine, count, lat_us);
    (void)clock_gettime(CLOCK_MONOTONIC, &stop);
    (void)send_frame(mine, STOP_ID, NULL, 0U);
    int status = 0;
    (void)waitpid(child, &status, 0);
    if (failed != 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        return 1;
    }
    double secs = seconds_between(&start, &stop);
    qsort(lat_us, count, sizeof *lat_us, compare_double);
    printf("{\"round_trips\": %u, \"seconds\": %.6f, \"round_trips_per_s\": %.1f, "
           "\"median_us\": %.1f, \"p99_us\": %.1f}\n",
           count, secs, (double)count / secs, lat_us[count / 2U], lat_us[(count * 99U) / 100U]);
    return 0;
}

int main(int argc, char **argv)
{
    char *end = NULL;
    unsigned long count = (argc == 3) ? strtoul(argv[2], &end, 10) : 0UL;
    if (argc != 3 || end == argv[2] || *end != '\0' || count == 0UL || count > MAX_COUNT) {
        fprintf(stderr, "usage: porpoise_pingpong CHANNEL COUNT (1..%d), got %d arguments\n",
                MAX_COUNT, argc - 1);
        return 2;
    }
    int mine = open_socket(argv[1], RSP_ID, RSP_ID);
    int theirs = open_socket(argv[1], REQ_ID, STOP_ID);
    double *lat_us = calloc(count, sizeof *lat_us);
    int rc = 2;
    if (mine >= 0 && theirs >= 0 && lat_us != NULL) {
        rc = measure(mine, theirs, (uint32_t)count, lat_us);
    }
    free(lat_us);
    if (mine >= 0) {
        (void)close(mine);
    }
    if (theirs >= 0) {
        (void)close(theirs);
    }
    return rc;
}
