/*
 * The operating-system side of porpoise_ecu_node (porpoise_ecu_node.c): its command line,
 * its socket (a raw AF_CAN socket on a channel, or one already open: --fd) and the frames
 * it writes. Host code: POSIX and Linux headers, not firmware (no MISRA claim).
 */
#ifndef PORPOISE_ECU_NODE_IO_H
#define PORPOISE_ECU_NODE_IO_H

#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

/* The CAN frames on the socket: struct can_frame and struct canfd_frame, in bytes. */
#define PORPOISE_NODE_FRAME_BYTES 16
#define PORPOISE_NODE_FD_FRAME_BYTES 72

typedef struct {
    const char *channel;    /* the CAN interface, or NULL with fd */
    const char *ready_file; /* written once the socket is ready, or NULL */
    int fd;                 /* a socket already open (the host tests' socket pair), or -1 */
    double timeout_s;       /* the idle timeout: no frame for this long ends the run */
    int rcvbuf;             /* the socket's receive buffer [bytes] */
    int status_each_frame;  /* 1: an EcuStatus after every SensorData frame of a run */
    int schedule;           /* 1: run the compiled-in speed schedule (--schedule) */
    int laser;              /* 1: run the compiled-in laser firmware (--laser) */
    int busy_poll;          /* 1: poll the socket (MSG_DONTWAIT), never block in a read */
} porpoise_node_options_t;

int porpoise_node_parse(int argc, char **argv, porpoise_node_options_t *o);
int porpoise_node_open(const porpoise_node_options_t *o);
int porpoise_node_send(int fd, uint32_t id, const uint8_t *data, uint8_t len);
ssize_t porpoise_node_read(int fd, uint8_t *frame, size_t size, const porpoise_node_options_t *o);

#endif /* PORPOISE_ECU_NODE_IO_H */
