/* The real-time side: publish functions.  No lock, no allocation, no system call: each
 * fills the next slot of its stream's ring and commits it (internal.h). */
#define _POSIX_C_SOURCE 200809L
#include <string.h>
#include <time.h>

#include "internal.h"

/* "no locks": the atomics the real-time side uses must be lock-free on this target */
_Static_assert(ATOMIC_INT_LOCK_FREE == 2, "atomic int must be lock-free");
_Static_assert(ATOMIC_LONG_LOCK_FREE == 2 && ATOMIC_LLONG_LOCK_FREE == 2,
               "64-bit atomics must be lock-free");

static inline uint64_t bits_of(double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

static inline int live(vsrig_server *s) {
    return atomic_load_explicit(&s->accepting, memory_order_acquire);
}

static inline uint64_t next_order(vsrig_server *s) {
    return atomic_fetch_add_explicit(&s->order, 1, memory_order_relaxed);
}

static inline void advance_time(vsrig_server *s, double t) {
    atomic_store_explicit(&s->rig_time_bits, bits_of(t), memory_order_relaxed);
}

int vsrig_publish_encoder(vsrig_server *s, uint32_t tick, double t, const int32_t counts[2],
                          const double q[2], const double qd[2]) {
    if (!live(s)) return -1;
    ring *r = &s->rings[VSRIG_ENCODER];
    uint64_t seq;
    rec_encoder *e = ring_slot(r, &seq);
    e->order = next_order(s);
    e->tick = tick;
    e->t = t;
    e->counts[0] = counts[0], e->counts[1] = counts[1];
    e->q[0] = q[0], e->q[1] = q[1];
    e->qd[0] = qd[0], e->qd[1] = qd[1];
    ring_commit(r, seq);
    advance_time(s, t);
    return 0;
}

int vsrig_publish_torque(vsrig_server *s, uint32_t tick, double t, const double tau[2],
                         const double tau_demand[2], const int32_t dac[2]) {
    if (!live(s)) return -1;
    ring *r = &s->rings[VSRIG_TORQUE];
    uint64_t seq;
    rec_torque *e = ring_slot(r, &seq);
    e->order = next_order(s);
    e->tick = tick;
    e->t = t;
    e->tau[0] = tau[0], e->tau[1] = tau[1];
    e->demand[0] = tau_demand[0], e->demand[1] = tau_demand[1];
    e->dac[0] = dac[0], e->dac[1] = dac[1];
    ring_commit(r, seq);
    atomic_store_explicit(&s->torque_bits[0], bits_of(tau[0]), memory_order_relaxed);
    atomic_store_explicit(&s->torque_bits[1], bits_of(tau[1]), memory_order_relaxed);
    advance_time(s, t);
    return 0;
}

int vsrig_publish_camera(vsrig_server *s, uint32_t frame, double t_capture, uint32_t tick,
                         const double xs[2], int valid) {
    if (!live(s)) return -1;
    ring *r = &s->rings[VSRIG_CAMERA];
    uint64_t seq;
    rec_camera *e = ring_slot(r, &seq);
    e->order = next_order(s);
    e->frame = frame;
    e->t = t_capture;
    e->tick = tick;
    e->xs[0] = xs[0], e->xs[1] = xs[1];
    e->valid = valid ? 1 : 0;
    ring_commit(r, seq);
    return 0;
}

int vsrig_publish_state(vsrig_server *s, uint32_t tick, double t, const vsrig_state *st) {
    if (!live(s)) return -1;
    ring *r = &s->rings[VSRIG_STATE];
    uint64_t seq;
    rec_state *e = ring_slot(r, &seq);
    e->order = next_order(s);
    e->tick = tick;
    e->t = t;
    e->st = *st;
    if (e->st.n_theta < 0) e->st.n_theta = 0;
    if (e->st.n_theta > VSRIG_MAX_THETA) e->st.n_theta = VSRIG_MAX_THETA;
    ring_commit(r, seq);
    return 0;
}

int vsrig_publish_event(vsrig_server *s, const vsrig_event *ev) {
    if (!live(s)) return -1;
    ring *r = &s->rings[VSRIG_EVENTS];
    uint64_t seq;
    rec_event *e = ring_slot(r, &seq);
    e->order = next_order(s);
    e->e = *ev;
    e->e.text[VSRIG_EVENT_TEXT - 1] = '\0';
    if (e->e.n_fields < 0) e->e.n_fields = 0;
    if (e->e.n_fields > VSRIG_EVENT_FIELDS) e->e.n_fields = VSRIG_EVENT_FIELDS;
    ring_commit(r, seq);
    return 0;
}

int vsrig_publish_truth(vsrig_server *s, uint32_t tick, double t, const double q[2],
                        const double qd[2], const double z[2], const double xs[2]) {
    if (!live(s)) return -1;
    ring *r = &s->rings[VSRIG_TRUTH];
    uint64_t seq;
    rec_truth *e = ring_slot(r, &seq);
    e->order = next_order(s);
    e->tick = tick;
    e->t = t;
    for (int j = 0; j < 2; j++) {
        e->q[j] = q[j], e->qd[j] = qd[j], e->z[j] = z[j], e->xs[j] = xs[j];
    }
    ring_commit(r, seq);
    return 0;
}

int vsrig_rt_end_requested(const vsrig_server *s) {
    return atomic_load_explicit(&((vsrig_server *)s)->end_request, memory_order_acquire);
}

void vsrig_rt_finish(vsrig_server *s, int reason, double t) {
    vsrig_event e;
    if (reason == VSRIG_WATCHDOG) {
        vsrig_event_init(&e, t, "error", "watchdog",
                         "no request from the client within watchdog_s: trial ended, torque "
                         "zeroed");
        vsrig_event_num(&e, "watchdog_s", s->watchdog_s);
        vsrig_publish_event(s, &e);
    } else if (reason == VSRIG_STOPPED || reason == VSRIG_SHUTDOWN) {
        vsrig_event_init(&e, t, "warning", "stopped",
                         reason == VSRIG_STOPPED ? "stopped on request: torque zeroed"
                                                 : "shutdown on request: torque zeroed");
        vsrig_publish_event(s, &e);
    } else if (reason == VSRIG_ERROR) {
        vsrig_event_init(&e, t, "error", "rig-error", "the firmware failed: trial ended, "
                         "torque zeroed");
        vsrig_publish_event(s, &e);
    }
    if (reason != VSRIG_COMPLETE && reason != VSRIG_JOINT_LIMIT) {
        vsrig_event_init(&e, t, "info", "trial-end", "trial ended");
        vsrig_event_str(&e, "reason", vsrig_reason_name(reason));
        vsrig_event_pair(&e, "tau", 0.0, 0.0);
        vsrig_publish_event(s, &e);
    }
    atomic_store_explicit(&s->torque_bits[0], 0, memory_order_relaxed);
    atomic_store_explicit(&s->torque_bits[1], 0, memory_order_relaxed);
    atomic_store_explicit(&s->finished_reason, reason, memory_order_relaxed);
    atomic_store_explicit(&s->accepting, 0, memory_order_release);
    atomic_store_explicit(&s->rt_done, 1, memory_order_release);
}

static void copy_bounded(char *dst, const char *src, size_t cap) {
    size_t i = 0;
    if (src != NULL)
        for (; i + 1 < cap && src[i] != '\0'; i++) dst[i] = src[i];
    dst[i] = '\0';
}

void vsrig_event_init(vsrig_event *e, double t, const char *level, const char *code,
                      const char *text) {
    e->t = t;
    e->level = level;
    e->code = code;
    copy_bounded(e->text, text, sizeof e->text);
    e->n_fields = 0;
}

static vsrig_field *add_field(vsrig_event *e, const char *key, int type) {
    if (e->n_fields >= VSRIG_EVENT_FIELDS) return NULL;
    vsrig_field *f = &e->data[e->n_fields++];
    f->key = key;
    f->type = type;
    f->i = 0;
    f->d[0] = f->d[1] = 0.0;
    f->s = NULL;
    return f;
}

void vsrig_event_int(vsrig_event *e, const char *key, int64_t v) {
    vsrig_field *f = add_field(e, key, VSRIG_F_INT);
    if (f) f->i = v;
}

void vsrig_event_num(vsrig_event *e, const char *key, double v) {
    vsrig_field *f = add_field(e, key, VSRIG_F_NUM);
    if (f) f->d[0] = v;
}

void vsrig_event_pair(vsrig_event *e, const char *key, double a, double b) {
    vsrig_field *f = add_field(e, key, VSRIG_F_PAIR);
    if (f) f->d[0] = a, f->d[1] = b;
}

void vsrig_event_str(vsrig_event *e, const char *key, const char *static_value) {
    vsrig_field *f = add_field(e, key, VSRIG_F_STR);
    if (f) f->s = static_value;
}

const char *vsrig_reason_name(int reason) {
    switch (reason) {
    case VSRIG_COMPLETE: return "complete";
    case VSRIG_STOPPED: return "stopped";
    case VSRIG_WATCHDOG: return "watchdog";
    case VSRIG_JOINT_LIMIT: return "joint-limit";
    case VSRIG_SHUTDOWN: return "shutdown";
    case VSRIG_ERROR: return "error";
    default: return "running";
    }
}

double vsrig_now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double vsrig_mono(void) { return vsrig_now_s(); }
