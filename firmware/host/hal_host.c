/* hal_host.c: the reference firmware built for the host, for tests and rehearsal (docs/firmware.md).
 *
 *   invpend_rig_host [--onboard] [--port N]
 *
 * The link is UDP on 127.0.0.1:N (0, the default: any free port; the port is printed on stderr as
 * "listening on udp:127.0.0.1:N"). The hardware is a plant in another process, asked over this process's standard
 * input and output, a line each: hal_read() writes "R" and reads back "cart_count pole_count switches";
 * hal_motor() writes "M command enable". The timer is the host's monotonic clock: invpend_rig_tick() runs every
 * INVPEND_PERIOD_S on an absolute deadline, invpend_rig_poll() whenever the link has bytes. End of input ends it.
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "../invpend_hal.h"
#include "../invpend_rig.h"

#ifndef INVPEND_CONTROLLER_HEADER
#define INVPEND_CONTROLLER_HEADER "controller.h"
#endif
#include INVPEND_CONTROLLER_HEADER

static int sock = -1;
static struct sockaddr_in peer;
static int have_peer = 0;
static double start_s = 0.0;

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

void hal_read(int32_t *cart_count, int32_t *pole_count, uint8_t *switches)
{
    long x = 0, theta = 0;
    unsigned flags = 0;
    fputs("R\n", stdout);
    fflush(stdout);
    if (scanf("%ld %ld %u", &x, &theta, &flags) != 3) exit(0); /* the plant is gone */
    *cart_count = (int32_t)x;
    *pole_count = (int32_t)theta;
    *switches = (uint8_t)flags;
}

void hal_motor(float command, int enable)
{
    /* the board's own clock beside each command: the PC reads these lines late when it is busy */
    printf("M %.9g %d %lu\n", (double)command, enable, (unsigned long)hal_micros());
    fflush(stdout);
}

uint32_t hal_micros(void)
{
    return (uint32_t)(unsigned long long)((now_s() - start_s) * 1e6);
}

int hal_link_read(uint8_t *buffer, int max)
{
    struct sockaddr_in from;
    socklen_t size = sizeof from;
    ssize_t n = recvfrom(sock, buffer, (size_t)max, MSG_DONTWAIT, (struct sockaddr *)&from, &size);
    if (n <= 0) return 0;
    peer = from;
    have_peer = 1;
    return (int)n;
}

void hal_link_write(const uint8_t *bytes, int count)
{
    if (have_peer) sendto(sock, bytes, (size_t)count, 0, (struct sockaddr *)&peer, sizeof peer);
}

int main(int argc, char **argv)
{
    struct sockaddr_in here;
    socklen_t size = sizeof here;
    int i, port = 0, mode = INVPEND_MODE_PC;
    double deadline;
    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--onboard") == 0) mode = INVPEND_MODE_ONBOARD;
        else if (strcmp(argv[i], "--port") == 0 && i + 1 < argc) port = atoi(argv[++i]);
        else {
            fprintf(stderr, "usage: %s [--onboard] [--port N]\n", argv[0]);
            return 2;
        }
    }
    sock = socket(AF_INET, SOCK_DGRAM, 0);
    memset(&here, 0, sizeof here);
    here.sin_family = AF_INET;
    here.sin_port = htons((uint16_t)port);
    here.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (sock < 0 || bind(sock, (struct sockaddr *)&here, sizeof here) != 0) {
        perror("invpend_rig_host: bind");
        return 2;
    }
    getsockname(sock, (struct sockaddr *)&here, &size);
    fprintf(stderr, "listening on udp:127.0.0.1:%d (%s mode)\n", ntohs(here.sin_port),
            mode == INVPEND_MODE_ONBOARD ? "on-board" : "PC");
    fflush(stderr);
    start_s = now_s();
    invpend_rig_init(mode);
    deadline = now_s() + INVPEND_PERIOD_S;
    for (;;) {
        double left = deadline - now_s();
        if (left <= 0.0) {
            invpend_rig_tick();
            deadline += INVPEND_PERIOD_S;
            continue;
        }
        {
            fd_set ready;
            struct timeval wait;
            FD_ZERO(&ready);
            FD_SET(sock, &ready);
            wait.tv_sec = (long)left;
            wait.tv_usec = (long)((left - (double)wait.tv_sec) * 1e6);
            if (select(sock + 1, &ready, NULL, NULL, &wait) > 0) invpend_rig_poll();
        }
    }
}
