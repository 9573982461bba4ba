/* The protocol thread of the daemon library: vsctl-rig/2 exactly as docs/rig-protocol.md
 * says, on non-blocking sockets in one poll(2) loop.  It never touches the real-time side
 * except through atomics and the rings (internal.h): the trial runs apart from the network.
 *
 * Per connection: a bounded input buffer (a client frame is at most 65 536 bytes, refused from
 * its header otherwise), an output buffer (replies never wait for the client; more than
 * 8 MiB unread closes the connection), the handshake within 10 s, a begun frame complete
 * within 10 s, closed after idle_s without a request.  The streaming connection (the sink)
 * reads the rings at the pace the client takes the bytes, at most 1 MiB waiting in its
 * output buffer, merging the streams in publish order.
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <math.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "internal.h"

#define MAX_REQUEST 65536
#define SEND_HIGH (1u << 20)
#define REPLY_CAP (8u << 20)
#define FRAME_S 10.0
#define HANDSHAKE_S 10.0
#define POLL_MS 2
#define IDLE_POLL_MS 50
#define KERNEL_SNDBUF (256 * 1024)

typedef union {
    rec_encoder enc;
    rec_torque tor;
    rec_camera cam;
    rec_state st;
    rec_event ev;
    rec_truth tr;
} any_rec;

static const size_t REC_SIZE[VSRIG_NSTREAMS + 1] = {
    0, sizeof(rec_encoder), sizeof(rec_torque), sizeof(rec_camera), sizeof(rec_state),
    sizeof(rec_event), sizeof(rec_truth)};

typedef struct conn {
    int fd;
    char peer[64];
    int authed;
    int dead;          /* close now */
    int closing;       /* close once the output is flushed */
    double opened, last_req, frame_began, closing_since;
    char nonce[33];
    unsigned char *in;
    size_t in_len;
    unsigned char *out;
    size_t out_off, out_len, out_cap;
    /* streaming cursor (when this connection is the sink) */
    uint64_t next[VSRIG_NSTREAMS + 1];
    int peeked[VSRIG_NSTREAMS + 1];
    any_rec peek[VSRIG_NSTREAMS + 1];
    int finished_sent;
    struct conn *link;
} conn;

static void logf_(vsrig_server *s, const char *fmt, ...) {
    if (s->o.log == NULL) return;
    char line[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    s->o.log(s->o.user, line);
}

static double bits_double(uint64_t u) {
    double x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/* ---- output ------------------------------------------------------------------------------ */

static size_t pending(const conn *c) { return c->out_len - c->out_off; }

static unsigned char *out_reserve(conn *c, size_t n) {
    if (c->out_off > 0 && (c->out_off == c->out_len || c->out_len + n > c->out_cap)) {
        memmove(c->out, c->out + c->out_off, c->out_len - c->out_off);
        c->out_len -= c->out_off;
        c->out_off = 0;
    }
    if (c->out_len + n > c->out_cap) {
        size_t cap = c->out_cap ? c->out_cap : 65536;
        while (cap < c->out_len + n) cap *= 2;
        unsigned char *b = realloc(c->out, cap);
        if (b == NULL) return NULL;
        c->out = b;
        c->out_cap = cap;
    }
    return c->out + c->out_len;
}

static void send_json(vsrig_server *s, conn *c, cJSON *msg) {
    if (c->dead) return;
    vsrig_json_exact(msg);
    char *text = cJSON_PrintUnformatted(msg);
    if (text == NULL) return;
    size_t n = strlen(text);
    if (pending(c) > REPLY_CAP) {
        logf_(s, "client %s does not read its replies: connection closed", c->peer);
        c->dead = 1;
        free(text);
        return;
    }
    unsigned char *p = out_reserve(c, n + 5);
    if (p != NULL) {
        uint32_t len = (uint32_t)n + 1;
        p[0] = (unsigned char)(len >> 24), p[1] = (unsigned char)(len >> 16);
        p[2] = (unsigned char)(len >> 8), p[3] = (unsigned char)len;
        p[4] = 1;
        memcpy(p + 5, text, n);
        c->out_len += n + 5;
    } else {
        c->dead = 1;
    }
    free(text);
}

/* A reply: fields (may be NULL) is consumed. */
static void reply(vsrig_server *s, conn *c, const cJSON *id, const char *err_type,
                  const char *err_msg, cJSON *fields) {
    cJSON *m = cJSON_CreateObject();
    cJSON_AddStringToObject(m, "type", "reply");
    cJSON_AddItemToObject(m, "id", id ? cJSON_Duplicate(id, 1) : cJSON_CreateNull());
    cJSON_AddBoolToObject(m, "ok", err_type == NULL);
    if (fields != NULL) {
        cJSON *f = fields->child;
        while (f != NULL) {
            cJSON *nx = f->next;
            cJSON_AddItemToObject(m, f->string, cJSON_DetachItemViaPointer(fields, f));
            f = nx;
        }
        cJSON_Delete(fields);
    }
    if (err_type != NULL) {
        cJSON *e = cJSON_AddObjectToObject(m, "error");
        cJSON_AddStringToObject(e, "type", err_type);
        cJSON_AddStringToObject(e, "message", err_msg ? err_msg : "");
    }
    send_json(s, c, m);
    cJSON_Delete(m);
}

/* ---- the trial ------------------------------------------------------------------------- */

static const char *state_name(int st) {
    static const char *names[] = {"idle", "configured", "armed", "running", "finished"};
    return names[st];
}

static cJSON *next_seq_json(vsrig_server *s) {
    cJSON *o = cJSON_CreateObject();
    for (int k = 1; k <= VSRIG_NSTREAMS; k++) {
        char key[12];
        snprintf(key, sizeof key, "%d", k);
        cJSON_AddNumberToObject(o, key, s->rings[k].slots ? (double)ring_head(&s->rings[k])
                                                          : 0.0);
    }
    return o;
}

static void request_end(vsrig_server *s, int reason) {
    if (s->state == T_CONFIGURED || s->state == T_ARMED) {
        s->state = T_FINISHED;
        s->reason = reason;
        return;
    }
    if (s->state != T_RUNNING) return;
    int none = 0;
    atomic_compare_exchange_strong(&s->end_request, &none, reason);
    if (s->o.ops && s->o.ops->ending) s->o.ops->ending(s->o.user, reason);
}

static void poll_trial(vsrig_server *s) {
    if (s->state == T_RUNNING && atomic_load_explicit(&s->rt_done, memory_order_acquire)) {
        s->state = T_FINISHED;
        s->reason = atomic_load(&s->finished_reason);
        logf_(s, "%s finished (%s) at rig time %.3f s", s->trial_id,
              vsrig_reason_name(s->reason),
              bits_double(atomic_load(&s->rig_time_bits)));
    }
}

static void watchdog(vsrig_server *s, double now) {
    if (s->state != T_RUNNING || atomic_load(&s->end_request) != 0) return;
    if (s->last_request != s->wd_heard) {
        s->wd_heard = s->last_request;
        s->wd_silence = now - s->wd_heard;
        s->wd_last_tick = now;
        return;
    }
    double dt = now - s->wd_last_tick;
    s->wd_last_tick = now;
    double heard = s->wd_heard;
    s->wd_silence += dt < 0.1 ? dt : 0.1;  /* a late tick (the daemon's own stall) counts 2 × 50 ms */
    if (s->wd_silence <= s->watchdog_s && now - heard <= 2 * s->watchdog_s) return;
    logf_(s, "%s: watchdog, no request for %.2f s", s->trial_id, now - heard);
    request_end(s, VSRIG_WATCHDOG);
}

static void set_sink(vsrig_server *s, conn *c, const uint64_t from[VSRIG_NSTREAMS + 1]) {
    s->sink = c;
    for (int k = 1; k <= VSRIG_NSTREAMS; k++) {
        c->next[k] = from ? from[k] : ring_head(&s->rings[k]);
        c->peeked[k] = 0;
    }
    c->finished_sent = 0;
}

static void fill_sink(vsrig_server *s) {
    conn *c = s->sink;
    if (c == NULL || c->dead || !s->have_info) return;
    unsigned char frame[MAX_SAMPLE_FRAME];
    while (pending(c) < SEND_HIGH) {
        int best = 0;
        for (int k = 1; k <= VSRIG_NSTREAMS; k++) {
            if (!c->peeked[k]) {
                ring *r = &s->rings[k];
                for (;;) {
                    int got = ring_read(r, c->next[k], &c->peek[k]);
                    if (got == RING_OK) {
                        c->peeked[k] = 1;
                    } else if (got == RING_GONE) {
                        uint64_t oldest = ring_oldest(r) + 1;  /* a slot of margin */
                        if (oldest > c->next[k]) {
                            s->dropped += oldest - c->next[k];
                            logf_(s, "client %s is too slow: %" PRIu64 " samples left the "
                                  "buffer before it read them", c->peer, oldest - c->next[k]);
                            c->next[k] = oldest;
                        }
                        continue;
                    }
                    break;
                }
            }
            if (c->peeked[k] && (best == 0 || c->peek[k].enc.order < c->peek[best].enc.order))
                best = k;
        }
        if (best == 0) break;
        size_t n = encode_record(best, c->next[best], &c->peek[best], frame, sizeof frame);
        c->next[best]++;
        c->peeked[best] = 0;
        if (n == 0) {
            logf_(s, "bug: a stream-%d sample could not be encoded", best);
            continue;
        }
        unsigned char *p = out_reserve(c, n);
        if (p == NULL) {
            c->dead = 1;
            return;
        }
        memcpy(p, frame, n);
        c->out_len += n;
    }
    if (s->state != T_FINISHED || c->finished_sent || pending(c) >= SEND_HIGH) return;
    for (int k = 1; k <= VSRIG_NSTREAMS; k++)
        if (c->peeked[k] || c->next[k] < ring_head(&s->rings[k])) return;
    cJSON *m = cJSON_CreateObject();
    cJSON_AddStringToObject(m, "type", "trial-finished");
    cJSON_AddStringToObject(m, "trial_id", s->trial_id);
    cJSON_AddStringToObject(m, "reason", vsrig_reason_name(s->reason));
    cJSON_AddItemToObject(m, "next_seq", next_seq_json(s));
    cJSON_AddNumberToObject(m, "dropped", (double)s->dropped);
    send_json(s, c, m);
    cJSON_Delete(m);
    c->finished_sent = 1;
}

/* ---- commands ------------------------------------------------------------------------------ */

typedef struct {
    const char *type;
    char msg[512];
} req_error;

static int fail(req_error *e, const char *type, const char *fmt, ...) {
    e->type = type;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->msg, sizeof e->msg, fmt, ap);
    va_end(ap);
    return -1;
}

static int need(vsrig_server *s, int mask, const char *what, req_error *e) {
    if (s->state != T_IDLE && (mask & (1 << s->state))) return 0;
    return fail(e, "wrong-state", "the rig is %s; this needs %s", state_name(s->state), what);
}

static int own(vsrig_server *s, conn *c, const cJSON *msg, double now, req_error *e) {
    if (c == s->owner) return 0;
    const cJSON *secret = cJSON_GetObjectItemCaseSensitive(msg, "secret");
    if (cJSON_IsString(secret) && s->secret[0] && vsrig_proofs_match(secret->valuestring,
                                                                      s->secret)) {
        s->owner = c;
        s->last_request = now;
        return 0;
    }
    return fail(e, "not-owner", "this trial belongs to another connection: requests about it "
                "need the secret its configure returned");
}

static void free_info(vsrig_server *s) {
    if (!s->have_info) return;
    free(s->info.experiment_params);
    free(s->info.rig_config);
    free(s->info.truth);
    memset(&s->info, 0, sizeof s->info);
    s->have_info = 0;
}

static cJSON *parsed_or_null(const char *text) {
    cJSON *j = text ? cJSON_Parse(text) : NULL;
    return j ? j : cJSON_CreateNull();
}

static cJSON *cmd_configure(vsrig_server *s, conn *c, const cJSON *msg, req_error *e) {
    if (s->state == T_ARMED || s->state == T_RUNNING) {
        fail(e, "wrong-state", "a trial is %s; stop it first", state_name(s->state));
        return NULL;
    }
    const cJSON *spec = cJSON_GetObjectItemCaseSensitive(msg, "trial");
    if (!cJSON_IsObject(spec)) {
        fail(e, "bad-request", "configure needs a trial object");
        return NULL;
    }
    const cJSON *wd = cJSON_GetObjectItemCaseSensitive(spec, "watchdog_s");
    double watchdog = 1.0;
    if (wd != NULL) {
        if (!cJSON_IsNumber(wd)) {
            fail(e, "invalid-trial", "duration_s and watchdog_s must be numbers");
            return NULL;
        }
        watchdog = wd->valuedouble;
    }
    if (!(watchdog >= 0.5 && watchdog <= 10.0)) {
        fail(e, "invalid-trial", "watchdog_s %g: expected 0.5 to 10 s", watchdog);
        return NULL;
    }
    cJSON *exact = cJSON_Duplicate(spec, 1);
    vsrig_json_exact(exact);
    char *text = cJSON_PrintUnformatted(exact);
    cJSON_Delete(exact);
    vsrig_trial_info info;
    memset(&info, 0, sizeof info);
    char err_type[32] = "";
    char err[400] = "";
    int rc = s->o.ops->configure(s->o.user, text, &info, err_type, err, sizeof err);
    free(text);
    if (rc != 0) {
        free(info.experiment_params), free(info.rig_config), free(info.truth);
        fail(e, err_type[0] ? (strcmp(err_type, "bad-request") == 0 ? "bad-request"
                                                                      : "invalid-trial")
                            : "invalid-trial", "%s", err);
        return NULL;
    }
    /* the trial's rings: the resume buffer, sized for buffer_s of each stream */
    for (int k = 1; k <= VSRIG_NSTREAMS; k++) {
        double rate = info.rate_hz[k] > 0 ? info.rate_hz[k] : 1.0;
        size_t want = (size_t)ceil(rate * s->o.buffer_s * 1.05) + 16;
        if (k == VSRIG_EVENTS && want < 4096) want = 4096;
        if (s->rings[k].slots == NULL || s->ring_entries[k] < want) {
            ring_free(&s->rings[k]);
            if (ring_init(&s->rings[k], REC_SIZE[k], want) != 0) {
                free(info.experiment_params), free(info.rig_config), free(info.truth);
                fail(e, "internal-error", "out of memory for the resume buffer");
                return NULL;
            }
            s->ring_entries[k] = want;
        }
        ring_reset(&s->rings[k]);
    }
    free_info(s);
    s->info = info;
    s->have_info = 1;
    s->watchdog_s = watchdog;
    s->counter++;
    char nonce[33];
    vsrig_nonce(nonce);
    snprintf(s->trial_id, sizeof s->trial_id, "rigd-%u-%.8s", s->counter, nonce);
    vsrig_nonce(s->secret);
    s->owner = c;
    s->state = T_CONFIGURED;
    s->reason = 0;
    s->dropped = 0;
    if (s->sink) s->sink = NULL;
    atomic_store(&s->order, 0);
    atomic_store(&s->end_request, 0);
    atomic_store(&s->rt_done, 0);
    atomic_store(&s->finished_reason, 0);
    atomic_store(&s->rig_time_bits, 0);
    atomic_store(&s->torque_bits[0], 0);
    atomic_store(&s->torque_bits[1], 0);
    logf_(s, "configured %s: %.1f s", s->trial_id, info.duration_s);
    cJSON *r = cJSON_CreateObject();
    cJSON_AddStringToObject(r, "trial_id", s->trial_id);
    cJSON_AddStringToObject(r, "secret", s->secret);
    cJSON_AddNumberToObject(r, "ticks", (double)info.ticks);
    cJSON_AddNumberToObject(r, "watchdog_s", watchdog);
    cJSON_AddItemToObject(r, "experiment_params", parsed_or_null(info.experiment_params));
    if (info.truth) cJSON_AddItemToObject(r, "truth", parsed_or_null(info.truth));
    cJSON_AddItemToObject(r, "rig_config", parsed_or_null(info.rig_config));
    cJSON_AddBoolToObject(r, "publishes_state", info.publishes_state);
    return r;
}

static cJSON *trial_id_reply(vsrig_server *s) {
    cJSON *r = cJSON_CreateObject();
    cJSON_AddStringToObject(r, "trial_id", s->trial_id);
    return r;
}

static cJSON *cmd_arm(vsrig_server *s, conn *c, const cJSON *msg, double now, req_error *e) {
    if (need(s, 1 << T_CONFIGURED, "configured", e) || own(s, c, msg, now, e)) return NULL;
    char err[256] = "";
    if (s->o.ops->arm && s->o.ops->arm(s->o.user, err, sizeof err) != 0) {
        fail(e, "internal-error", "arm failed: %s", err);
        return NULL;
    }
    s->state = T_ARMED;
    return trial_id_reply(s);
}

static cJSON *cmd_start(vsrig_server *s, conn *c, const cJSON *msg, double now, req_error *e) {
    if (need(s, 1 << T_ARMED, "armed", e) || own(s, c, msg, now, e)) return NULL;
    s->last_request = now;
    s->wd_silence = 0.0;
    s->wd_last_tick = s->wd_heard = now;
    atomic_store(&s->end_request, 0);
    atomic_store(&s->rt_done, 0);
    atomic_store_explicit(&s->accepting, 1, memory_order_release);
    set_sink(s, c, NULL);
    char err[256] = "";
    if (s->o.ops->start(s->o.user, err, sizeof err) != 0) {
        atomic_store(&s->accepting, 0);
        s->state = T_FINISHED;
        s->reason = VSRIG_ERROR;
        fail(e, "internal-error", "start failed: %s", err);
        return NULL;
    }
    s->state = T_RUNNING;
    logf_(s, "started %s", s->trial_id);
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    char ns[32];
    snprintf(ns, sizeof ns, "%lld", (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec);
    cJSON *r = trial_id_reply(s);
    cJSON_AddRawToObject(r, "started_at_ns", ns);
    return r;
}

static cJSON *cmd_stop(vsrig_server *s, conn *c, const cJSON *msg, double now, req_error *e) {
    if (need(s, (1 << T_CONFIGURED) | (1 << T_ARMED) | (1 << T_RUNNING) | (1 << T_FINISHED),
             "configured or armed or running or finished", e) || own(s, c, msg, now, e))
        return NULL;
    request_end(s, VSRIG_STOPPED);
    return trial_id_reply(s);
}

static cJSON *cmd_status(vsrig_server *s) {
    cJSON *r = cJSON_CreateObject();
    cJSON_AddStringToObject(r, "state", state_name(s->state));
    if (s->state == T_IDLE) return r;
    cJSON_AddStringToObject(r, "trial_id", s->trial_id);
    cJSON_AddNumberToObject(r, "rig_time", bits_double(atomic_load(&s->rig_time_bits)));
    cJSON_AddItemToObject(r, "next_seq", next_seq_json(s));
    double tau[2] = {bits_double(atomic_load(&s->torque_bits[0])),
                     bits_double(atomic_load(&s->torque_bits[1]))};
    if (s->state == T_FINISHED) tau[0] = tau[1] = 0.0;
    cJSON_AddItemToObject(r, "torque", cJSON_CreateDoubleArray(tau, 2));
    if (s->state == T_FINISHED)
        cJSON_AddStringToObject(r, "reason", vsrig_reason_name(s->reason));
    else
        cJSON_AddNullToObject(r, "reason");
    cJSON_AddNumberToObject(r, "dropped", (double)s->dropped);
    return r;
}

static cJSON *cmd_resume(vsrig_server *s, conn *c, const cJSON *msg, double now,
                         req_error *e) {
    const cJSON *tid = cJSON_GetObjectItemCaseSensitive(msg, "trial_id");
    if (s->state == T_IDLE || !cJSON_IsString(tid) || strcmp(tid->valuestring, s->trial_id)) {
        char shown[80] = "null";
        if (cJSON_IsString(tid)) snprintf(shown, sizeof shown, "'%.64s'", tid->valuestring);
        fail(e, "unknown-trial", "no trial %s on this rig", shown);
        return NULL;
    }
    if (s->state == T_CONFIGURED || s->state == T_ARMED) {
        fail(e, "wrong-state", "trial %s is %s, not started", s->trial_id,
             state_name(s->state));
        return NULL;
    }
    const cJSON *secret = cJSON_GetObjectItemCaseSensitive(msg, "secret");
    if (!cJSON_IsString(secret) || !vsrig_proofs_match(secret->valuestring, s->secret)) {
        fail(e, "not-owner", "resume of %s needs the secret its configure returned",
             s->trial_id);
        return NULL;
    }
    const cJSON *wanted = cJSON_GetObjectItemCaseSensitive(msg, "from");
    uint64_t from[VSRIG_NSTREAMS + 1] = {0};
    if (wanted != NULL && !cJSON_IsObject(wanted)) {
        fail(e, "bad-request", "resume: from is an object {stream: first_seq}");
        return NULL;
    }
    const cJSON *item;
    cJSON_ArrayForEach(item, wanted) {
        const char *key = item->string;
        char *end = NULL;
        long k = strtol(key, &end, 10);
        int digits = key[0] >= '0' && key[0] <= '9' && end && *end == '\0';
        double v = cJSON_IsNumber(item) ? item->valuedouble : -1.0;
        if (!digits || k < 1 || k > VSRIG_NSTREAMS || !cJSON_IsNumber(item) || v < 0 ||
            v != floor(v) || v > 9007199254740992.0) {
            fail(e, "bad-request", "resume: from['%.16s']: expected a stream number and a "
                 "sequence number >= 0", key);
            return NULL;
        }
        from[k] = (uint64_t)v;
    }
    uint64_t resent = 0;
    for (int k = 1; k <= VSRIG_NSTREAMS; k++) {
        uint64_t head = ring_head(&s->rings[k]), oldest = ring_oldest(&s->rings[k]) + 1;
        if (oldest > head) oldest = head;
        if (from[k] < oldest) {
            s->dropped += oldest - from[k];
            from[k] = oldest;
        }
        if (from[k] < head) resent += head - from[k];
    }
    s->owner = c;
    s->last_request = now;
    set_sink(s, c, from);
    logf_(s, "client %s resumed %s: %" PRIu64 " buffered samples re-sent", c->peer,
          s->trial_id, resent);
    cJSON *r = trial_id_reply(s);
    cJSON_AddNumberToObject(r, "resent", (double)resent);
    cJSON_AddStringToObject(r, "state", state_name(s->state));
    return r;
}

static void dispatch(vsrig_server *s, conn *c, const char *payload, size_t n, double now) {
    if (c == s->owner) s->last_request = now;  /* only the owner's requests feed the watchdog */
    cJSON *msg = cJSON_ParseWithLength(payload, n);
    req_error e = {NULL, ""};
    cJSON *fields = NULL;
    const cJSON *id = NULL;
    if (msg == NULL) {
        fail(&e, "bad-request", "not JSON");
    } else if (!cJSON_IsObject(msg)) {
        fail(&e, "bad-request", "a control message is a JSON object");
    } else {
        id = cJSON_GetObjectItemCaseSensitive(msg, "id");
        const cJSON *cmd = cJSON_GetObjectItemCaseSensitive(msg, "cmd");
        const char *name = cJSON_IsString(cmd) ? cmd->valuestring : "";
        if (strcmp(name, "configure") == 0) fields = cmd_configure(s, c, msg, &e);
        else if (strcmp(name, "arm") == 0) fields = cmd_arm(s, c, msg, now, &e);
        else if (strcmp(name, "start") == 0) fields = cmd_start(s, c, msg, now, &e);
        else if (strcmp(name, "stop") == 0) fields = cmd_stop(s, c, msg, now, &e);
        else if (strcmp(name, "status") == 0) fields = cmd_status(s);
        else if (strcmp(name, "heartbeat") == 0) fields = cJSON_CreateObject();
        else if (strcmp(name, "resume") == 0) fields = cmd_resume(s, c, msg, now, &e);
        else fail(&e, "bad-request", "unknown command %.64s", cJSON_IsString(cmd) ? name
                                                                              : "(not a string)");
    }
    if (e.type != NULL) {
        reply(s, c, id, e.type, e.msg, NULL);
        cJSON_Delete(fields);
    } else {
        reply(s, c, id, NULL, NULL, fields);
    }
    cJSON_Delete(msg);
}

static void handshake(vsrig_server *s, conn *c, const char *payload, size_t n) {
    cJSON *msg = cJSON_ParseWithLength(payload, n);
    const cJSON *id = cJSON_IsObject(msg) ? cJSON_GetObjectItemCaseSensitive(msg, "id") : NULL;
    const cJSON *cmd = cJSON_IsObject(msg) ? cJSON_GetObjectItemCaseSensitive(msg, "cmd")
                                           : NULL;
    const cJSON *ver = cJSON_IsObject(msg) ? cJSON_GetObjectItemCaseSensitive(msg, "version")
                                           : NULL;
    c->closing = 1;  /* unless the handshake succeeds */
    if (!cJSON_IsObject(msg)) {
        reply(s, c, NULL, "bad-request", "expected hello first (a JSON object)", NULL);
    } else if (!cJSON_IsString(cmd) || strcmp(cmd->valuestring, "hello") != 0) {
        reply(s, c, id, "bad-request", "expected hello first", NULL);
    } else if (!cJSON_IsNumber(ver) || ver->valuedouble != VSRIG_VERSION) {
        char m[160];
        snprintf(m, sizeof m, "protocol version is not supported; this daemon speaks %s/%d",
                 VSRIG_PROTOCOL, VSRIG_VERSION);
        reply(s, c, id, "unsupported-version", m, NULL);
        logf_(s, "refused a client speaking another protocol version");
    } else {
        cJSON *fields = cJSON_CreateObject();
        cJSON_AddStringToObject(fields, "protocol", VSRIG_PROTOCOL);
        cJSON_AddNumberToObject(fields, "version", VSRIG_VERSION);
        int ok = 1;
        if (s->token != NULL) {
            const cJSON *cn = cJSON_GetObjectItemCaseSensitive(msg, "nonce");
            const cJSON *pr = cJSON_GetObjectItemCaseSensitive(msg, "proof");
            char want[65], mine[65];
            ok = cJSON_IsString(cn) && cn->valuestring[0] && strlen(cn->valuestring) <= 128 &&
                 cJSON_IsString(pr);
            if (ok) {
                vsrig_proof(s->token, s->token_len, c->nonce, cn->valuestring, "client", want);
                ok = vsrig_proofs_match(pr->valuestring, want);
            }
            if (ok) {
                vsrig_proof(s->token, s->token_len, c->nonce, cn->valuestring, "server", mine);
                cJSON_AddStringToObject(fields, "proof", mine);
            }
        }
        if (ok) {
            reply(s, c, id, NULL, NULL, fields);
            c->authed = 1;
            c->closing = 0;
            logf_(s, "client %s connected", c->peer);
        } else {
            cJSON_Delete(fields);
            reply(s, c, id, "auth-failed", "authentication failed: wrong or missing token",
                  NULL);
            logf_(s, "refused a client: authentication failed");
        }
    }
    cJSON_Delete(msg);
}

/* ---- connections ------------------------------------------------------------------------- */

static void read_conn(vsrig_server *s, conn *c, double now) {
    for (;;) {
        size_t room = 4 + MAX_REQUEST - c->in_len;
        if (room == 0) break;
        ssize_t got = recv(c->fd, c->in + c->in_len, room, MSG_DONTWAIT);
        if (got == 0) {
            c->dead = 1;
            return;
        }
        if (got < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) c->dead = 1;
            break;
        }
        c->in_len += (size_t)got;
        if ((size_t)got < room) break;
        /* the buffer is full: a whole frame is in it; process, then read on */
        break;
    }
    size_t off = 0;
    while (!c->dead && !c->closing && c->in_len - off >= 5) {
        const unsigned char *h = c->in + off;
        uint32_t len = (uint32_t)h[0] << 24 | (uint32_t)h[1] << 16 | (uint32_t)h[2] << 8 | h[3];
        if (len < 1 || len > MAX_REQUEST) {
            char m[128];
            snprintf(m, sizeof m, "frame length %u: expected 1 to %d from a client", len,
                     MAX_REQUEST);
            reply(s, c, NULL, "bad-request", m, NULL);
            logf_(s, "client %s: %s: closed", c->peer, m);
            c->closing = 1;
            break;
        }
        if (c->in_len - off < 4 + (size_t)len) break;
        int kind = h[4];
        const char *payload = (const char *)h + 5;
        size_t n = len - 1;
        off += 4 + (size_t)len;
        c->last_req = now;
        if (!c->authed) {
            handshake(s, c, payload, n);
        } else {
            if (kind != 1)
                reply(s, c, NULL, "bad-request", "clients send control frames only", NULL);
            else
                dispatch(s, c, payload, n, now);
        }
    }
    if (off > 0) {
        memmove(c->in, c->in + off, c->in_len - off);
        c->in_len -= off;
    }
    /* the 10 s limit runs from the start of the frame now waiting (if any) */
    if (c->in_len == 0) c->frame_began = 0.0;
    else if (off > 0 || c->frame_began == 0.0) c->frame_began = now;
}

static void write_conn(conn *c) {
    while (pending(c) > 0) {
        ssize_t n = send(c->fd, c->out + c->out_off, pending(c), MSG_DONTWAIT | MSG_NOSIGNAL);
        if (n < 0) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) c->dead = 1;
            return;
        }
        c->out_off += (size_t)n;
    }
    c->out_off = c->out_len = 0;
}

static void drop_conn(vsrig_server *s, conn *c) {
    if (s->sink == c) s->sink = NULL;
    if (s->owner == c) s->owner = NULL;  /* the trial waits for a resume with its secret */
    logf_(s, "client %s disconnected", c->peer);
    close(c->fd);
    free(c->in);
    free(c->out);
    free(c);
    s->n_conns--;
}

static void accept_conns(vsrig_server *s, double now) {
    for (;;) {
        struct sockaddr_storage ss;
        socklen_t sl = sizeof ss;
        int fd = accept(s->listen_fd, (struct sockaddr *)&ss, &sl);
        if (fd < 0) return;
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
        int one = 1;
        setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        /* a fixed kernel send buffer (no autotuning to 4 MiB): what a slow client can hold is
         * the 1 MiB of SEND_HIGH plus this, the rest waits in the rings */
        int sndbuf = KERNEL_SNDBUF;
        setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
        conn *c = calloc(1, sizeof *c);
        if (c == NULL || (c->in = malloc(4 + MAX_REQUEST)) == NULL) {
            free(c);
            close(fd);
            continue;
        }
        c->fd = fd;
        char host[48] = "?", serv[16] = "?";
        getnameinfo((struct sockaddr *)&ss, sl, host, sizeof host, serv, sizeof serv,
                    NI_NUMERICHOST | NI_NUMERICSERV);
        snprintf(c->peer, sizeof c->peer, "%s:%s", host, serv);
        c->opened = c->last_req = now;
        s->n_conns++;
        c->link = s->conns;
        s->conns = c;
        if (s->n_conns > s->o.max_connections) {
            char m[96];
            snprintf(m, sizeof m, "this rig serves at most %d connections",
                     s->o.max_connections);
            reply(s, c, NULL, "busy", m, NULL);
            logf_(s, "refused %s: %d connections already", c->peer, s->o.max_connections);
            c->closing = 1;
            c->authed = 1;  /* nothing more is read from it */
            continue;
        }
        vsrig_nonce(c->nonce);
        cJSON *h = cJSON_CreateObject();
        cJSON_AddStringToObject(h, "type", "hello");
        cJSON_AddStringToObject(h, "protocol", VSRIG_PROTOCOL);
        int versions[1] = {VSRIG_VERSION};
        cJSON_AddItemToObject(h, "versions", cJSON_CreateIntArray(versions, 1));
        cJSON_AddStringToObject(h, "server", "vsctl-rigd 0.1");
        cJSON_AddStringToObject(h, "rig_id", s->rig_id);
        cJSON_AddBoolToObject(h, "simulated", s->o.simulated);
        cJSON_AddStringToObject(h, "auth", s->token ? "hmac-sha256" : "none");
        cJSON_AddStringToObject(h, "nonce", c->nonce);
        send_json(s, c, h);
        cJSON_Delete(h);
    }
}

static void timers(vsrig_server *s, conn *c, double now) {
    if (c->dead) return;
    if (c->closing) {  /* its last reply waits for a client that does not read: give up */
        if (c->closing_since == 0.0) c->closing_since = now;
        if (now - c->closing_since > FRAME_S) c->dead = 1;
        return;
    }
    if (!c->authed && now - c->opened > HANDSHAKE_S) {
        logf_(s, "client %s: no handshake within %g s: closed", c->peer, HANDSHAKE_S);
        c->dead = 1;
    } else if (c->authed && now - c->last_req > s->o.idle_s) {
        logf_(s, "client %s idle for %g s: closed", c->peer, s->o.idle_s);
        c->dead = 1;
    } else if (c->frame_began > 0 && now - c->frame_began > FRAME_S) {
        logf_(s, "client %s: a frame not completed within %g s: closed", c->peer, FRAME_S);
        c->dead = 1;
    }
}

static void *serve(void *arg) {
    vsrig_server *s = arg;
    struct pollfd *fds = NULL;
    size_t fds_cap = 0;
    double quit_by = 0.0;
    for (;;) {
        if (atomic_load(&s->quit)) {
            /* shutting down: end the trial (torque to zero) and let the streaming client have
             * its last samples and trial-finished ("shutdown"), for at most 5 s */
            double now = vsrig_mono();
            if (quit_by == 0.0) {
                quit_by = now + 5.0;
                request_end(s, VSRIG_SHUTDOWN);
            }
            int drained = s->sink == NULL || s->sink->dead ||
                          (s->sink->finished_sent && pending(s->sink) == 0);
            if (now > quit_by || (s->state != T_RUNNING && drained)) break;
        }
        size_t n = 2 + (size_t)s->n_conns;
        if (n > fds_cap) {
            fds_cap = n * 2;
            struct pollfd *f = realloc(fds, fds_cap * sizeof *f);
            if (f == NULL) break;
            fds = f;
        }
        fds[0] = (struct pollfd){.fd = s->listen_fd, .events = POLLIN};
        fds[1] = (struct pollfd){.fd = s->wake[0], .events = POLLIN};
        size_t i = 2;
        for (conn *c = s->conns; c; c = c->link, i++) {
            short ev = 0;
            if (!c->closing) ev |= POLLIN;
            if (pending(c) > 0) ev |= POLLOUT;
            fds[i] = (struct pollfd){.fd = c->fd, .events = ev};
        }
        /* the rings are polled every 2 ms while a trial runs or a client catches up (the real-
         * time side never makes the system call a wake-up would need); otherwise only the
         * timers need the loop */
        int busy = s->state == T_RUNNING || (s->sink != NULL && !s->sink->finished_sent);
        poll(fds, (nfds_t)i, busy ? POLL_MS : IDLE_POLL_MS);
        double now = vsrig_mono();
        if (fds[0].revents & POLLIN) accept_conns(s, now);
        if (fds[1].revents & POLLIN) {
            char b[16];
            if (read(s->wake[0], b, sizeof b) < 0) { /* nothing to do */ }
        }
        for (conn *c = s->conns; c; c = c->link)
            if (!c->dead && !c->closing) read_conn(s, c, now);
        poll_trial(s);
        watchdog(s, now);
        fill_sink(s);
        for (conn *c = s->conns; c; c = c->link) {
            if (!c->dead && pending(c) > 0) write_conn(c);
            if (c->closing && pending(c) == 0) c->dead = 1;
            timers(s, c, now);
        }
        for (conn **pc = &s->conns; *pc;) {
            conn *c = *pc;
            if (c->dead) {
                *pc = c->link;
                drop_conn(s, c);
            } else {
                pc = &c->link;
            }
        }
    }
    free(fds);
    return NULL;
}

/* ---- lifecycle ------------------------------------------------------------------------- */

static int is_loopback(const char *host) {
    struct addrinfo *res = NULL, hints = {.ai_socktype = SOCK_STREAM};
    if (getaddrinfo(host, NULL, &hints, &res) != 0) return 0;
    int all = 1;
    for (struct addrinfo *a = res; a; a = a->ai_next) {
        if (a->ai_family == AF_INET) {
            uint32_t ip = ntohl(((struct sockaddr_in *)a->ai_addr)->sin_addr.s_addr);
            if ((ip >> 24) != 127) all = 0;
        } else if (a->ai_family == AF_INET6) {
            struct in6_addr *ip = &((struct sockaddr_in6 *)a->ai_addr)->sin6_addr;
            if (!IN6_IS_ADDR_LOOPBACK(ip)) all = 0;
        } else {
            all = 0;
        }
    }
    freeaddrinfo(res);
    return all;
}

vsrig_server *vsrig_server_new(const vsrig_server_opts *opts, char *err, size_t errlen) {
    const char *host = opts->host ? opts->host : "127.0.0.1";
    if (opts->ops == NULL || opts->ops->configure == NULL || opts->ops->start == NULL) {
        snprintf(err, errlen, "the firmware must provide configure and start");
        return NULL;
    }
    if (opts->token == NULL && !is_loopback(host)) {
        snprintf(err, errlen, "refusing to serve on %s: a non-loopback address needs a token "
                 "(--token-file; clients authenticate by challenge-response)", host);
        return NULL;
    }
    vsrig_server *s = calloc(1, sizeof *s);
    if (s == NULL) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    s->o = *opts;
    snprintf(s->host, sizeof s->host, "%s", host);
    snprintf(s->rig_id, sizeof s->rig_id, "%s", opts->rig_id ? opts->rig_id : "rigd");
    if (s->o.buffer_s <= 0) s->o.buffer_s = 10.0;
    if (s->o.idle_s <= 0) s->o.idle_s = 60.0;
    if (s->o.max_connections <= 0) s->o.max_connections = 32;
    if (opts->token != NULL) {
        s->token = malloc(opts->token_len ? opts->token_len : 1);
        memcpy(s->token, opts->token, opts->token_len);
        s->token_len = opts->token_len;
    }
    s->o.token = NULL;
    s->o.host = s->host;
    s->o.rig_id = s->rig_id;
    s->listen_fd = -1;
    s->wake[0] = s->wake[1] = -1;
    struct addrinfo *res = NULL, hints = {.ai_socktype = SOCK_STREAM, .ai_flags = AI_PASSIVE};
    char port[16];
    snprintf(port, sizeof port, "%d", opts->port);
    int rc = getaddrinfo(host, port, &hints, &res);
    if (rc != 0) {
        snprintf(err, errlen, "cannot resolve %s: %s", host, gai_strerror(rc));
        vsrig_server_free(s);
        return NULL;
    }
    int fd = socket(res->ai_family, SOCK_STREAM, 0);
    int one = 1;
    if (fd >= 0) setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (fd < 0 || bind(fd, res->ai_addr, res->ai_addrlen) != 0 || listen(fd, 64) != 0) {
        snprintf(err, errlen, "cannot listen on %s:%d: %s", host, opts->port, strerror(errno));
        if (fd >= 0) close(fd);
        freeaddrinfo(res);
        vsrig_server_free(s);
        return NULL;
    }
    freeaddrinfo(res);
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    s->listen_fd = fd;
    struct sockaddr_storage ss;
    socklen_t sl = sizeof ss;
    getsockname(fd, (struct sockaddr *)&ss, &sl);
    s->port = ss.ss_family == AF_INET ? ntohs(((struct sockaddr_in *)&ss)->sin_port)
                                      : ntohs(((struct sockaddr_in6 *)&ss)->sin6_port);
    if (pipe(s->wake) != 0) {
        snprintf(err, errlen, "pipe: %s", strerror(errno));
        vsrig_server_free(s);
        return NULL;
    }
    return s;
}

int vsrig_server_port(const vsrig_server *s) { return s->port; }

int vsrig_server_start(vsrig_server *s) {
    if (pthread_create(&s->thread, NULL, serve, s) != 0) return -1;
    s->thread_started = 1;
    return 0;
}

void vsrig_server_free(vsrig_server *s) {
    if (s == NULL) return;
    if (s->thread_started) {
        atomic_store(&s->quit, 1);
        if (write(s->wake[1], "q", 1) < 0) { /* the poll times out anyway */ }
        pthread_join(s->thread, NULL);
    }
    if (s->state == T_RUNNING) {
        atomic_store(&s->end_request, VSRIG_SHUTDOWN);
        if (s->o.ops && s->o.ops->ending) s->o.ops->ending(s->o.user, VSRIG_SHUTDOWN);
        double until = vsrig_mono() + 5.0;
        while (!atomic_load(&s->rt_done) && vsrig_mono() < until) {
            struct timespec ts = {0, 1000000};
            nanosleep(&ts, NULL);
        }
    }
    if (s->o.ops && s->o.ops->join) s->o.ops->join(s->o.user);
    while (s->conns) {
        conn *c = s->conns;
        s->conns = c->link;
        drop_conn(s, c);
    }
    free_info(s);
    for (int k = 1; k <= VSRIG_NSTREAMS; k++) ring_free(&s->rings[k]);
    if (s->listen_fd >= 0) close(s->listen_fd);
    if (s->wake[0] >= 0) close(s->wake[0]), close(s->wake[1]);
    free(s->token);
    free(s);
}
