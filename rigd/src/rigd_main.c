/* vsctl-rigd: the reference acquisition daemon — the daemon library serving vsctl-rig/2, the
 * reference firmware in a paced 1 kHz trial thread, on the simulated HAL (--sim-hal).  A
 * drop-in for `vsctl rig serve --sim` as far as `vsctl record --rig HOST:PORT` is concerned.
 *
 *   vsctl-rigd --sim-hal [--host 127.0.0.1] [--port 7411] [--token-file FILE]
 *              [--buffer-s 10] [--idle-timeout 60] [--max-connections 32] [--rt-priority N]
 */
#define _GNU_SOURCE
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "fw.h"

typedef struct {
    vsrig_server *srv;
    vsrig_config *cfg;      /* the configured trial */
    vsrig_firmware *fw;
    vsrig_hal *hal;
    pthread_t rt;
    int rt_running;
    int rt_priority;
    /* tick timing of the last trial (lateness of each wake-up against its deadline) */
    double late_max_us, late_sum_us;
    long late_n, late_over_100us;
} daemon_t;

static void log_line(void *user, const char *line) {
    (void)user;
    fprintf(stderr, "vsctl-rigd: %s\n", line);
    fflush(stderr);
}

static void join_rt(daemon_t *d) {
    if (d->rt_running) {
        pthread_join(d->rt, NULL);
        d->rt_running = 0;
    }
}

static void drop_trial(daemon_t *d) {
    join_rt(d);
    vsrig_firmware_free(d->fw);
    vsrig_sim_hal_free(d->hal);
    vsrig_config_free(d->cfg);
    d->fw = NULL, d->hal = NULL, d->cfg = NULL;
}

static int configure(void *user, const char *trial_json, vsrig_trial_info *info,
                     char *err_type, char *err, size_t errlen) {
    daemon_t *d = user;
    cJSON *spec = cJSON_Parse(trial_json);
    int rc = -1;
    vsrig_config *cfg = NULL;
    vsrig_firmware *fw = NULL;
    const cJSON *ex = cJSON_GetObjectItemCaseSensitive(spec, "experiment");
    const cJSON *dur = cJSON_GetObjectItemCaseSensitive(spec, "duration_s");
    const char *experiment = "visual-servo";
    strcpy(err_type, "invalid-trial");
    /* the contract (types and ranges of every key, the rules between keys) first */
    cfg = vsrig_config_from_trial(trial_json, err, errlen);
    if (cfg == NULL) goto out;
    if (cJSON_IsString(ex)) experiment = ex->valuestring;
    double duration = cJSON_IsNumber(dur) ? dur->valuedouble : 0.0;  /* 0: the planned length */
    fw = vsrig_firmware_new(cfg, experiment, duration, err, errlen);
    if (fw == NULL) goto out;
    drop_trial(d);  /* the previous trial has ended (the library refuses otherwise) */
    d->cfg = cfg, d->fw = fw;
    cfg = NULL, fw = NULL;
    info->ticks = vsrig_firmware_ticks(d->fw);
    info->duration_s = vsrig_firmware_duration(d->fw);
    double fs = d->cfg->control_hz;
    info->rate_hz[VSRIG_ENCODER] = info->rate_hz[VSRIG_TORQUE] = fs;
    info->rate_hz[VSRIG_STATE] = info->rate_hz[VSRIG_TRUTH] = fs;
    info->rate_hz[VSRIG_CAMERA] = d->cfg->camera_hz;
    /* events at their worst: a saturation onset every other tick, an invalid frame each */
    info->rate_hz[VSRIG_EVENTS] = fs / 2 + d->cfg->camera_hz;
    info->publishes_state = vsrig_firmware_publishes_state(d->fw);
    info->experiment_params = vsrig_firmware_params_json(d->fw);
    info->rig_config = strdup(d->cfg->json);
    info->truth = vsrig_truth_json(d->cfg);
    rc = 0;
out:
    vsrig_firmware_free(fw);
    vsrig_config_free(cfg);
    cJSON_Delete(spec);
    return rc;
}

static int timespec_add_ns(struct timespec *t, long ns) {
    t->tv_nsec += ns;
    while (t->tv_nsec >= 1000000000L) t->tv_nsec -= 1000000000L, t->tv_sec++;
    return 0;
}

/* The trial thread: one control tick per period at absolute deadlines (no drift), the
 * firmware's tick, then sleep.  This is where an RTAI task would run the same calls. */
static void *trial_thread(void *arg) {
    daemon_t *d = arg;
    if (d->rt_priority > 0) {
        struct sched_param sp = {.sched_priority = d->rt_priority};
        if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0)
            log_line(NULL, "could not get SCHED_FIFO: running at normal priority");
    }
    long period_ns = (long)llround(1e9 / d->cfg->control_hz);
    long ticks = vsrig_firmware_ticks(d->fw);
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    int reason = VSRIG_COMPLETE;
    d->late_max_us = d->late_sum_us = 0.0;
    d->late_n = d->late_over_100us = 0;
    for (long k = 0; k < ticks; k++) {
        int r = vsrig_firmware_tick(d->fw, d->hal, d->srv, k);
        if (r != VSRIG_RUNNING) {
            reason = r;
            break;
        }
        timespec_add_ns(&next, period_ns);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {}
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        double late = (double)(now.tv_sec - next.tv_sec) * 1e6 +
                      (double)(now.tv_nsec - next.tv_nsec) * 1e-3;
        if (late > d->late_max_us) d->late_max_us = late;
        if (late > 100.0) d->late_over_100us++;
        d->late_sum_us += late;
        d->late_n++;
    }
    vsrig_firmware_finish(d->fw, d->hal, d->srv, reason);
    char line[200];
    snprintf(line, sizeof line, "trial thread: %ld ticks, wake-up lateness mean %.1f us, max "
             "%.1f us, %ld ticks later than 100 us", d->late_n,
             d->late_n ? d->late_sum_us / (double)d->late_n : 0.0, d->late_max_us,
             d->late_over_100us);
    log_line(NULL, line);
    return NULL;
}

static int start(void *user, char *err, size_t errlen) {
    daemon_t *d = user;
    join_rt(d);
    vsrig_sim_hal_free(d->hal);
    d->hal = vsrig_sim_hal_new(d->cfg);
    if (d->hal == NULL) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    if (pthread_create(&d->rt, NULL, trial_thread, d) != 0) {
        snprintf(err, errlen, "cannot start the trial thread");
        return -1;
    }
    d->rt_running = 1;
    return 0;
}

static void join(void *user) { join_rt(user); }

static void usage(void) {
    fprintf(stderr,
            "usage: vsctl-rigd --sim-hal [--host ADDR] [--port N] [--token-file FILE]\n"
            "                  [--buffer-s S] [--idle-timeout S] [--max-connections N]\n"
            "                  [--rt-priority N]\n");
}

/* 0, or -1 (errno set), -2 (empty), -3 (not a regular file: *kind says what).  The file is
 * opened non-blocking and checked on its descriptor before a byte is read: a FIFO named as
 * the token file is refused, not waited on. */
static int read_token(const char *path, unsigned char **tok, size_t *len, const char **kind) {
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return -1;
    struct stat st;
    if (fstat(fd, &st) != 0) {
        close(fd);
        return -1;
    }
    if (!S_ISREG(st.st_mode)) {
        *kind = S_ISDIR(st.st_mode)    ? "a directory"
                : S_ISFIFO(st.st_mode) ? "a named pipe (FIFO)"
                : S_ISCHR(st.st_mode)  ? "a character device"
                : S_ISBLK(st.st_mode)  ? "a block device"
                : S_ISSOCK(st.st_mode) ? "a socket"
                                       : "not a regular file";
        close(fd);
        return -3;
    }
    unsigned char buf[4096];
    ssize_t got = read(fd, buf, sizeof buf);
    int saved = errno;
    close(fd);
    if (got < 0) {
        errno = saved;
        return -1;
    }
    size_t n = (size_t)got;
    while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r' || buf[n - 1] == ' ')) n--;
    if (n == 0) return -2;
    *tok = malloc(n);
    if (*tok == NULL) return -1;
    memcpy(*tok, buf, n);
    *len = n;
    return 0;
}

int main(int argc, char **argv) {
    vsrig_server_opts o = {0};
    o.host = "127.0.0.1";
    o.port = VSRIG_DEFAULT_PORT;
    o.simulated = 1;
    o.rig_id = "simulated";
    o.log = log_line;
    int sim = 0;
    daemon_t d = {0};
    unsigned char *token = NULL;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--sim-hal") == 0) sim = 1;
        else if (strcmp(a, "--host") == 0 && v) o.host = v, i++;
        else if (strcmp(a, "--port") == 0 && v) o.port = atoi(v), i++;
        else if (strcmp(a, "--buffer-s") == 0 && v) o.buffer_s = atof(v), i++;
        else if (strcmp(a, "--idle-timeout") == 0 && v) o.idle_s = atof(v), i++;
        else if (strcmp(a, "--max-connections") == 0 && v) o.max_connections = atoi(v), i++;
        else if (strcmp(a, "--rt-priority") == 0 && v) d.rt_priority = atoi(v), i++;
        else if (strcmp(a, "--token-file") == 0 && v) {
            const char *kind = "";
            int rc = read_token(v, &token, &o.token_len, &kind);
            if (rc == -3) {
                fprintf(stderr, "vsctl-rigd: error: --token-file %s: not a regular file (%s)\n",
                        v, kind);
                return 2;
            }
            if (rc != 0) {
                fprintf(stderr, "vsctl-rigd: error: --token-file %s: %s\n", v,
                        rc == -1 ? strerror(errno) : "empty");
                return 2;
            }
            o.token = token;
            i++;
        } else {
            usage();
            return 2;
        }
    }
    if (!sim) {
        fprintf(stderr, "vsctl-rigd: error: this build has no hardware HAL: pass --sim-hal "
                "(a lab links libvsctl_rig.a with its own vsrig_hal; docs/rig-side.md)\n");
        return 2;
    }
    if (d.rt_priority > 0 && mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        fprintf(stderr, "vsctl-rigd: warning: mlockall failed (%s): pages may fault in the "
                "trial thread\n", strerror(errno));
    static const vsrig_firmware_ops ops = {configure, NULL, start, NULL, join};
    o.ops = &ops;
    o.user = &d;
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set, NULL);  /* every thread; the main thread waits for them */
    signal(SIGPIPE, SIG_IGN);
    char err[256];
    d.srv = vsrig_server_new(&o, err, sizeof err);
    if (d.srv == NULL) {
        fprintf(stderr, "vsctl-rigd: error: %s\n", err);
        free(token);
        return 2;
    }
    fprintf(stderr, "vsctl-rigd: listening on %s:%d (%s, simulated HAL)\n", o.host,
            vsrig_server_port(d.srv), token ? "with token authentication"
                                            : "loopback, no authentication");
    fflush(stderr);
    if (vsrig_server_start(d.srv) != 0) {
        fprintf(stderr, "vsctl-rigd: error: cannot start the protocol thread\n");
        return 2;
    }
    int sig = 0;
    sigwait(&set, &sig);
    log_line(NULL, "stopping");
    vsrig_server_free(d.srv);
    drop_trial(&d);
    free(token);
    return 0;
}
