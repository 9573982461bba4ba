/* Internal types of the daemon library: the per-stream rings and the server. */
#ifndef VSRIG_INTERNAL_H
#define VSRIG_INTERNAL_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include "vsctl_rig.h"

/* One record per ring slot.  `order` is the global publish order (k-way merge on send). */
typedef struct {
    uint64_t order;
    uint32_t tick;
    double t;
    int32_t counts[2];
    double q[2], qd[2];
} rec_encoder;

typedef struct {
    uint64_t order;
    uint32_t tick;
    double t;
    double tau[2], demand[2];
    int32_t dac[2];
} rec_torque;

typedef struct {
    uint64_t order;
    uint32_t frame, tick;
    double t;
    double xs[2];
    int valid;
} rec_camera;

typedef struct {
    uint64_t order;
    uint32_t tick;
    double t;
    vsrig_state st;
} rec_state;

typedef struct {
    uint64_t order;
    vsrig_event e;
} rec_event;

typedef struct {
    uint64_t order;
    uint32_t tick;
    double t;
    double q[2], qd[2], z[2], xs[2];
} rec_truth;

/* Lock-free single-producer ring that overwrites its oldest slot: the producer never waits.
 * Readers copy a slot and then check that the producer did not reach it meanwhile (the
 * seqlock pattern): seq is readable while head - seq <= cap - 1 before and after the copy. */
typedef struct {
    unsigned char *slots;
    size_t slot_size;
    uint64_t cap;   /* power of two */
    uint64_t mask;
    _Atomic uint64_t head;  /* next sequence number; written by the producer only */
} ring;

enum { RING_OK = 0, RING_NOT_YET = 1, RING_GONE = 2 };

int ring_init(ring *r, size_t slot_size, uint64_t min_entries);
void ring_free(ring *r);
void ring_reset(ring *r);
/* Producer: the slot for the next sequence number (fill it, then ring_commit). */
static inline void *ring_slot(ring *r, uint64_t *seq) {
    uint64_t h = atomic_load_explicit(&r->head, memory_order_relaxed);
    *seq = h;
    return r->slots + (h & r->mask) * r->slot_size;
}
static inline void ring_commit(ring *r, uint64_t seq) {
    atomic_store_explicit(&r->head, seq + 1, memory_order_release);
}
/* Consumer: copy entry seq into out. */
int ring_read(ring *r, uint64_t seq, void *out);
/* Consumer: the oldest sequence number still readable. */
uint64_t ring_oldest(ring *r);
static inline uint64_t ring_head(ring *r) {
    return atomic_load_explicit(&r->head, memory_order_acquire);
}

enum trial_state { T_IDLE = 0, T_CONFIGURED, T_ARMED, T_RUNNING, T_FINISHED };

struct conn;

struct vsrig_server {
    vsrig_server_opts o;
    char host[64];
    char rig_id[128];
    unsigned char *token;
    size_t token_len;
    int listen_fd;
    int port;
    int wake[2];
    pthread_t thread;
    int thread_started;
    atomic_int quit;

    /* the trial, shared with the RT side */
    ring rings[VSRIG_NSTREAMS + 1];
    size_t ring_entries[VSRIG_NSTREAMS + 1];
    _Atomic uint64_t order;
    atomic_int accepting;       /* 1 while the RT side's samples are kept */
    atomic_int end_request;     /* enum vsrig_reason, 0 none */
    atomic_int finished_reason; /* set by vsrig_rt_finish */
    atomic_int rt_done;         /* the RT side called vsrig_rt_finish */
    _Atomic uint64_t rig_time_bits;
    _Atomic uint64_t torque_bits[2];

    /* the trial, protocol thread only */
    int state;
    int reason;                 /* once finished */
    char trial_id[64];
    char secret[33];
    double watchdog_s;
    vsrig_trial_info info;
    int have_info;
    uint64_t dropped;
    unsigned counter;
    double last_request;        /* the owner's last request, monotonic s */
    double wd_silence, wd_last_tick, wd_heard;
    struct conn *owner;
    struct conn *sink;
    struct conn *conns;
    int n_conns;
};

/* encode.c: sample frames and JSON */
size_t encode_record(int stream, uint64_t seq, const void *rec, unsigned char *out,
                     size_t cap);
#define MAX_SAMPLE_FRAME 4096

/* contract.c: 0 when a configure's trial object satisfies the contract (trial_schema.h);
 * else -1 with "trial.<key>: got <value>, expected <what>" in err */
struct cJSON;
int vsrig_trial_check(const struct cJSON *trial, char *err, size_t errlen);

/* jsonnum.c: exact numbers in the JSON the daemon writes */
struct cJSON;
struct cJSON *vsrig_json_number(double d);
struct cJSON *vsrig_json_pair(const double v[2]);
void vsrig_json_exact(struct cJSON *tree);  /* every number of the tree, in place */

/* auth.c */
int vsrig_nonce(char out[33]);
void vsrig_proof(const unsigned char *token, size_t token_len, const char *server_nonce,
                 const char *client_nonce, const char *role, char out[65]);
int vsrig_proofs_match(const char *a, const char *b);

double vsrig_mono(void);

#endif
