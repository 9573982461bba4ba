/* Sample frames of vsctl-rig/2 (docs/rig-protocol.md, Samples): binary little-endian for the
 * encoder, torque and camera streams; JSON (cJSON) for the state, event and truth streams.
 * Runs on the protocol thread, never on the real-time side. */
#include <cjson/cJSON.h>
#include <string.h>

#include "internal.h"

static unsigned char *put_u32(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)v, p[1] = (unsigned char)(v >> 8);
    p[2] = (unsigned char)(v >> 16), p[3] = (unsigned char)(v >> 24);
    return p + 4;
}

static unsigned char *put_f64(unsigned char *p, double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    for (int i = 0; i < 8; i++) p[i] = (unsigned char)(u >> (8 * i));
    return p + 8;
}

static void put_be32(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)(v >> 24), p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8), p[3] = (unsigned char)v;
}

static cJSON *pair(const double v[2]) { return vsrig_json_pair(v); }

static void add_num(cJSON *o, const char *key, double d) {
    cJSON_AddItemToObject(o, key, vsrig_json_number(d));
}

static cJSON *json_of(int stream, const void *rec) {
    cJSON *o = cJSON_CreateObject();
    if (o == NULL) return NULL;
    if (stream == VSRIG_STATE) {
        const rec_state *r = rec;
        const vsrig_state *s = &r->st;
        cJSON_AddNumberToObject(o, "tick", r->tick);
        add_num(o, "t", r->t);
        cJSON_AddStringToObject(o, "mode", s->mode ? s->mode : "");
        cJSON_AddItemToObject(o, "xsd", pair(s->xsd));
        cJSON_AddItemToObject(o, "xsd_dot", pair(s->xsd_dot));
        cJSON_AddItemToObject(o, "xs_hat", pair(s->xs_hat));
        cJSON_AddItemToObject(o, "xs_dot_hat", pair(s->xs_dot_hat));
        cJSON_AddItemToObject(o, "s_sdelta", pair(s->s_sdelta));
        cJSON_AddItemToObject(o, "sq_hat", pair(s->sq_hat));
        cJSON_AddItemToObject(o, "xr_dot", pair(s->xr_dot));
        cJSON *th = cJSON_AddArrayToObject(o, "theta_hat");
        for (int i = 0; th != NULL && i < s->n_theta; i++)
            cJSON_AddItemToArray(th, vsrig_json_number(s->theta_hat[i]));
    } else if (stream == VSRIG_EVENTS) {
        const vsrig_event *e = &((const rec_event *)rec)->e;
        add_num(o, "t", e->t);
        cJSON_AddStringToObject(o, "level", e->level ? e->level : "info");
        cJSON_AddStringToObject(o, "code", e->code ? e->code : "");
        cJSON_AddStringToObject(o, "text", e->text);
        if (e->n_fields == 0) {
            cJSON_AddNullToObject(o, "data");
        } else {
            cJSON *d = cJSON_AddObjectToObject(o, "data");
            for (int i = 0; d != NULL && i < e->n_fields; i++) {
                const vsrig_field *f = &e->data[i];
                const char *k = f->key ? f->key : "?";
                switch (f->type) {
                case VSRIG_F_INT: cJSON_AddNumberToObject(d, k, (double)f->i); break;
                case VSRIG_F_NUM: add_num(d, k, f->d[0]); break;
                case VSRIG_F_PAIR: cJSON_AddItemToObject(d, k, pair(f->d)); break;
                case VSRIG_F_STR: cJSON_AddStringToObject(d, k, f->s ? f->s : ""); break;
                default: cJSON_AddNullToObject(d, k); break;
                }
            }
        }
    } else {
        const rec_truth *r = rec;
        cJSON_AddNumberToObject(o, "tick", r->tick);
        add_num(o, "t", r->t);
        cJSON_AddItemToObject(o, "q", pair(r->q));
        cJSON_AddItemToObject(o, "qd", pair(r->qd));
        cJSON_AddItemToObject(o, "z", pair(r->z));
        cJSON_AddItemToObject(o, "xs", pair(r->xs));
    }
    return o;
}

/* One frame (length, kind, stream, seq, payload) into out; its size, or 0 if it does not fit
 * (or JSON could not be built). */
size_t encode_record(int stream, uint64_t seq, const void *rec, unsigned char *out,
                     size_t cap) {
    if (cap < 10) return 0;
    unsigned char *p = out + 5;
    *p++ = (unsigned char)stream;
    p = put_u32(p, (uint32_t)seq);
    int kind = 2;
    if (stream == VSRIG_ENCODER) {
        const rec_encoder *r = rec;
        if (cap < 5 + 5 + 52) return 0;
        p = put_u32(p, r->tick);
        p = put_f64(p, r->t);
        p = put_u32(p, (uint32_t)r->counts[0]);
        p = put_u32(p, (uint32_t)r->counts[1]);
        for (int j = 0; j < 2; j++) p = put_f64(p, r->q[j]);
        for (int j = 0; j < 2; j++) p = put_f64(p, r->qd[j]);
    } else if (stream == VSRIG_TORQUE) {
        const rec_torque *r = rec;
        if (cap < 5 + 5 + 52) return 0;
        p = put_u32(p, r->tick);
        p = put_f64(p, r->t);
        for (int j = 0; j < 2; j++) p = put_f64(p, r->tau[j]);
        for (int j = 0; j < 2; j++) p = put_f64(p, r->demand[j]);
        p = put_u32(p, (uint32_t)r->dac[0]);
        p = put_u32(p, (uint32_t)r->dac[1]);
    } else if (stream == VSRIG_CAMERA) {
        const rec_camera *r = rec;
        if (cap < 5 + 5 + 33) return 0;
        p = put_u32(p, r->frame);
        p = put_f64(p, r->t);
        p = put_u32(p, r->tick);
        p = put_f64(p, r->xs[0]);
        p = put_f64(p, r->xs[1]);
        *p++ = (unsigned char)(r->valid ? 1 : 0);
    } else {
        kind = 3;
        cJSON *o = json_of(stream, rec);
        if (o == NULL) return 0;
        size_t room = cap - (size_t)(p - out);
        int ok = cJSON_PrintPreallocated(o, (char *)p, (int)room, 0);
        cJSON_Delete(o);
        if (!ok) return 0;
        p += strlen((char *)p);
    }
    size_t len = (size_t)(p - out);
    put_be32(out, (uint32_t)(len - 4));
    out[4] = (unsigned char)kind;
    return len;
}
