/* Reference-side peer for `cargo bench -p lcm`, built against the reference liblcm and the
 * C code that the reference lcm-gen generates from lcmtypes/ground.lcm.
 *   ref_peer codec N              encode/decode ground.telemetry_t N times; JSON ns/op
 *   ref_peer echo URL             republish every PING on PONG until a STOP arrives
 *   ref_peer rtt URL N SIZE       N round trips PING->PONG with a SIZE-byte payload; JSON
 *   ref_peer flood URL N SIZE     publish N SIZE-byte messages on FLOOD, then FLOOD_END
 *   ref_peer sink URL             count FLOOD until FLOOD_END; JSON received/bytes/seconds
 */
#include <lcm/lcm.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ground_telemetry_t.h"

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static void fill(ground_telemetry_t *t, ground_vec3_t *pts)
{
    memset(t, 0, sizeof(*t));
    t->utime = 1700000000000000LL;
    t->seq = 9;
    t->mode = 2;
    t->in_contact = 1;
    for (int i = 0; i < 7; i++) {
        t->joint_pos[i] = 0.1 * i;
        t->joint_vel[i] = 0.01 * i;
    }
    for (int i = 0; i < 6; i++)
        t->wrench[i] = 1.5f * i;
    t->tool_pos.x = 0.5;
    t->plate_normal.z = 1.0;
    t->n_points = 8;
    for (int i = 0; i < 8; i++) {
        pts[i].x = i;
        pts[i].y = 0.5;
        pts[i].z = -i;
    }
    t->points = pts;
    t->status = "hybrid force/position, registration converged";
}

static int codec(long n)
{
    ground_telemetry_t t;
    ground_vec3_t pts[8];
    fill(&t, pts);
    int size = ground_telemetry_t_encoded_size(&t);
    char *buf = malloc(size);
    volatile int sink = 0;
    double t0 = now_s();
    for (long i = 0; i < n; i++)
        sink += ground_telemetry_t_encode(buf, 0, size, &t);
    double t1 = now_s();
    for (long i = 0; i < n; i++) {
        ground_telemetry_t d;
        sink += ground_telemetry_t_decode(buf, 0, size, &d);
        ground_telemetry_t_decode_cleanup(&d);
    }
    double t2 = now_s();
    printf("{\"encoded_bytes\":%d,\"encode_ns\":%.1f,\"decode_ns\":%.1f}\n", size,
           (t1 - t0) * 1e9 / n, (t2 - t1) * 1e9 / n);
    free(buf);
    return sink > 0 ? 0 : 1;
}

static int stop = 0;

static void on_ping(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void) ch;
    lcm_publish((lcm_t *) u, "PONG", rb->data, rb->data_size);
}

static void on_stop(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void) rb;
    (void) ch;
    (void) u;
    stop = 1;
}

static int echo(const char *url)
{
    lcm_t *l = lcm_create(url);
    if (!l)
        return 1;
    lcm_subscribe(l, "PING", on_ping, l);
    lcm_subscribe(l, "STOP", on_stop, NULL);
    printf("READY\n");
    fflush(stdout);
    while (!stop)
        lcm_handle_timeout(l, 100);
    lcm_destroy(l);
    return 0;
}

static uint32_t want_seq;
static int got_pong;

static void on_pong(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void) ch;
    (void) u;
    uint32_t s;
    if (rb->data_size >= 4) {
        memcpy(&s, rb->data, 4);
        if (s == want_seq)
            got_pong = 1;
    }
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *) a, y = *(const double *) b;
    return x < y ? -1 : x > y;
}

static int rtt(const char *url, long n, int size)
{
    lcm_t *l = lcm_create(url);
    if (!l)
        return 1;
    lcm_subscribe(l, "PONG", on_pong, NULL);
    char *buf = calloc(1, size < 4 ? 4 : size);
    double *us = malloc(sizeof(double) * n);
    long ok = 0;
    for (long i = 0; i < n + 100; i++) { /* the first 100 are warm-up */
        want_seq = (uint32_t) i;
        memcpy(buf, &want_seq, 4);
        got_pong = 0;
        double t0 = now_s();
        lcm_publish(l, "PING", buf, size);
        while (!got_pong && now_s() - t0 < 1.0)
            lcm_handle_timeout(l, 100);
        double dt = (now_s() - t0) * 1e6;
        if (got_pong && i >= 100)
            us[ok++] = dt;
    }
    qsort(us, ok, sizeof(double), cmp_d);
    printf("{\"round_trips\":%ld,\"median_us\":%.1f,\"p99_us\":%.1f}\n", ok,
           ok ? us[ok / 2] : -1.0, ok ? us[(long) (ok * 0.99)] : -1.0);
    lcm_destroy(l);
    return ok == n ? 0 : 1;
}

static int flood(const char *url, long n, int size)
{
    lcm_t *l = lcm_create(url);
    if (!l)
        return 1;
    char *buf = calloc(1, size);
    for (long i = 0; i < n; i++)
        lcm_publish(l, "FLOOD", buf, size);
    for (int i = 0; i < 5; i++) {
        lcm_publish(l, "FLOOD_END", "", 0);
        struct timespec ts = {0, 20000000};
        nanosleep(&ts, NULL);
    }
    lcm_destroy(l);
    return 0;
}

static long received, rbytes;
static double t_first, t_last;
static int ended;

static void on_flood(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void) ch;
    (void) u;
    if (received == 0)
        t_first = now_s();
    t_last = now_s();
    received++;
    rbytes += rb->data_size;
}

static void on_end(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void) rb;
    (void) ch;
    (void) u;
    ended = 1;
}

static int sink(const char *url)
{
    lcm_t *l = lcm_create(url);
    if (!l)
        return 1;
    /* LCM queues at most 30 messages per subscription by default and drops the rest when
     * the handler falls behind; lift that so the transport, not the queue, is measured. */
    lcm_subscription_t *s = lcm_subscribe(l, "FLOOD", on_flood, NULL);
    lcm_subscription_set_queue_capacity(s, 1000000);
    lcm_subscribe(l, "FLOOD_END", on_end, NULL);
    printf("READY\n");
    fflush(stdout);
    double t0 = now_s();
    while (!ended && now_s() - t0 < 60)
        lcm_handle_timeout(l, 100);
    printf("{\"received\":%ld,\"bytes\":%ld,\"seconds\":%.6f}\n", received, rbytes, t_last - t_first);
    lcm_destroy(l);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 3 && !strcmp(argv[1], "codec"))
        return codec(atol(argv[2]));
    if (argc >= 3 && !strcmp(argv[1], "echo"))
        return echo(argv[2]);
    if (argc >= 5 && !strcmp(argv[1], "rtt"))
        return rtt(argv[2], atol(argv[3]), atoi(argv[4]));
    if (argc >= 5 && !strcmp(argv[1], "flood"))
        return flood(argv[2], atol(argv[3]), atoi(argv[4]));
    if (argc >= 3 && !strcmp(argv[1], "sink"))
        return sink(argv[2]);
    fprintf(stderr, "usage: see the comment at the top of ref_peer.c\n");
    return 2;
}
