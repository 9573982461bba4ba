/* rigd-bench: what the real-time side costs (benchmarks/rigd_cost.py runs it).
 *
 *   rigd-bench CONFIG.json [--seconds S] [--rt-priority N]
 *
 * CONFIG.json: a vsctl configuration table as JSON (what `configure` carries).
 *
 * 1. ns per publish call of each stream (10^6 calls each, best of 5 rounds, rings of the
 *    10 s resume buffer, nobody reading: the producer's own cost);
 * 2. µs per reference-firmware tick on the simulated HAL (controller + 10 plant sub-steps +
 *    every publish);
 * 3. the tick jitter of the simulated HAL loop: S seconds of the paced 1 kHz loop
 *    (clock_nanosleep to absolute deadlines), lateness of each wake-up against its deadline. */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fw.h"
#include "internal.h"

static char *slurp(const char *path) {
    FILE *f = fopen(path, "rb");
    if (f == NULL) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (b == NULL || fread(b, 1, (size_t)n, f) != (size_t)n) {
        fclose(f);
        free(b);
        return NULL;
    }
    b[n] = '\0';
    fclose(f);
    return b;
}

static vsrig_server *fake_server(double fs) {
    vsrig_server *s = calloc(1, sizeof *s);
    static const size_t size[VSRIG_NSTREAMS + 1] = {
        0, sizeof(rec_encoder), sizeof(rec_torque), sizeof(rec_camera), sizeof(rec_state),
        sizeof(rec_event), sizeof(rec_truth)};
    for (int k = 1; k <= VSRIG_NSTREAMS; k++)
        ring_init(&s->rings[k], size[k], (uint64_t)(fs * 10.5) + 16);
    atomic_store(&s->accepting, 1);
    s->watchdog_s = 2.0;
    return s;
}

static void free_server(vsrig_server *s) {
    for (int k = 1; k <= VSRIG_NSTREAMS; k++) ring_free(&s->rings[k]);
    free(s);
}

#define N 1000000
static double best_ns(vsrig_server *s, int which) {
    double best = 1e30;
    int32_t counts[2] = {1, 2}, dac[2] = {3, 4};
    double a[2] = {0.1, 0.2}, b[2] = {0.3, 0.4}, c[2] = {0.5, 0.6}, d[2] = {0.7, 0.8};
    vsrig_state st;
    memset(&st, 0, sizeof st);
    st.mode = "visual-servo";
    st.n_theta = 7;
    vsrig_event ev;
    vsrig_event_init(&ev, 1.0, "warning", "saturation", "torque demand beyond the limit");
    vsrig_event_pair(&ev, "tau_demand", 8.0, 1.0);
    vsrig_event_pair(&ev, "tau_max", 7.16, 3.82);
    for (int round = 0; round < 5; round++) {
        double t0 = vsrig_now_s();
        for (uint32_t i = 0; i < N; i++) {
            double t = i * 1e-3;
            switch (which) {
            case 0: vsrig_publish_encoder(s, i, t, counts, a, b); break;
            case 1: vsrig_publish_torque(s, i, t, a, b, dac); break;
            case 2: vsrig_publish_camera(s, i, t, i, a, 1); break;
            case 3: vsrig_publish_state(s, i, t, &st); break;
            case 4: vsrig_publish_event(s, &ev); break;
            default: vsrig_publish_truth(s, i, t, a, b, c, d); break;
            }
        }
        double ns = (vsrig_now_s() - t0) * 1e9 / N;
        if (ns < best) best = ns;
    }
    return best;
}

/* a protocol-thread stand-in: reads the newest encoder entries as fast as it can */
static atomic_int reader_stop;
static void *reader(void *arg) {
    vsrig_server *s = arg;
    rec_encoder e;
    uint64_t got = 0;
    while (!atomic_load_explicit(&reader_stop, memory_order_relaxed)) {
        uint64_t h = ring_head(&s->rings[VSRIG_ENCODER]);
        if (h > 0 && ring_read(&s->rings[VSRIG_ENCODER], h - 1, &e) == RING_OK) got++;
    }
    return (void *)(uintptr_t)got;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv) {
    double seconds = 5.0;
    int prio = 0;
    if (argc < 2) {
        fprintf(stderr, "usage: rigd-bench CONFIG.json [--seconds S] [--rt-priority N]\n");
        return 2;
    }
    char *json = slurp(argv[1]);
    if (json == NULL) {
        fprintf(stderr, "rigd-bench: cannot read %s\n", argv[1]);
        return 2;
    }
    for (int i = 2; i + 1 < argc; i += 2) {
        if (strcmp(argv[i], "--seconds") == 0) seconds = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--rt-priority") == 0) prio = atoi(argv[i + 1]);
    }
    char err[256];
    vsrig_config *c = vsrig_config_parse(json, err, sizeof err);
    free(json);
    if (c == NULL) {
        fprintf(stderr, "rigd-bench: %s\n", err);
        return 2;
    }
    vsrig_server *s = fake_server(c->control_hz);
    static const char *names[] = {"encoder", "torque", "camera", "state", "event", "truth"};
    for (int w = 0; w < 6; w++)
        printf("publish_%-8s %6.1f ns per call (best of 5 x 10^6)\n", names[w], best_ns(s, w));

    pthread_t th;
    atomic_store(&reader_stop, 0);
    pthread_create(&th, NULL, reader, s);
    printf("publish_%-8s %6.1f ns per call with a reader thread copying the newest entries\n",
           "encoder", best_ns(s, 0));
    atomic_store(&reader_stop, 1);
    pthread_join(th, NULL);

    /* firmware tick cost on the simulated HAL, unpaced */
    long ticks = 10000;
    vsrig_firmware *fw = vsrig_firmware_new(c, "visual-servo", ticks / c->control_hz, err,
                                            sizeof err);
    vsrig_hal *hal = vsrig_sim_hal_new(c);
    free_server(s);
    s = fake_server(c->control_hz);
    double t0 = vsrig_now_s();
    for (long k = 0; k < ticks; k++) vsrig_firmware_tick(fw, hal, s, k);
    double per_tick = (vsrig_now_s() - t0) * 1e6 / (double)ticks;
    printf("firmware tick      %6.2f us per tick (visual servo + sim HAL + publishes, %ld "
           "ticks)\n", per_tick, ticks);
    vsrig_firmware_free(fw);
    vsrig_sim_hal_free(hal);

    /* paced loop jitter */
    if (prio > 0) {
        struct sched_param sp = {.sched_priority = prio};
        if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0) {
            printf("SCHED_FIFO %d refused (%s): normal priority\n", prio, strerror(errno));
            prio = 0;
        }
    }
    ticks = (long)(seconds * c->control_hz);
    fw = vsrig_firmware_new(c, "visual-servo", seconds, err, sizeof err);
    hal = vsrig_sim_hal_new(c);
    free_server(s);
    s = fake_server(c->control_hz);
    double *late = malloc(sizeof *late * (size_t)ticks);
    long period_ns = (long)llround(1e9 / c->control_hz);
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (long k = 0; k < ticks; k++) {
        vsrig_firmware_tick(fw, hal, s, k);
        next.tv_nsec += period_ns;
        while (next.tv_nsec >= 1000000000L) next.tv_nsec -= 1000000000L, next.tv_sec++;
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {}
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        late[k] = (double)(now.tv_sec - next.tv_sec) * 1e6 +
                  (double)(now.tv_nsec - next.tv_nsec) * 1e-3;
    }
    qsort(late, (size_t)ticks, sizeof *late, cmp);
    double sum = 0;
    long over = 0;
    for (long k = 0; k < ticks; k++) sum += late[k], over += late[k] > 1000.0;
    printf("tick jitter        %ld ticks at %s: wake-up lateness mean %.1f us, median %.1f, "
           "p99 %.1f, p99.9 %.1f, max %.1f us; %ld ticks later than a whole period\n", ticks,
           prio ? "SCHED_FIFO" : "normal priority", sum / (double)ticks, late[ticks / 2],
           late[(long)(ticks * 0.99)], late[(long)(ticks * 0.999)], late[ticks - 1], over);
    free(late);
    vsrig_firmware_free(fw);
    vsrig_sim_hal_free(hal);
    free_server(s);
    vsrig_config_free(c);
    return 0;
}
