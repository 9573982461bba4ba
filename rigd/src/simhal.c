/* The simulated HAL: what the rig's hardware does, with a simulated plant — the model and
 * parameters of vsctl's simulated rig (vsctl/sim/rig.py, vsctl/sim/plant.py,
 * docs/controller.md), implemented again here:
 *
 *  - plant: rigid two-link arm, H q̈ + C q̇ + g = τ − F (paper eq. 1), LuGre friction F per
 *    joint (eq. 35), `sim.plant_substeps` semi-implicit Euler sub-steps per control tick under
 *    the zero-order-held DAC torque, the bristle state by the exact frozen-velocity update;
 *  - drive disturbances held over each tick: cogging τc·sin(n q) and white torque noise;
 *  - encoder: floor(q/Δ) counts, Δ = 2π/cpr;
 *  - camera: a capture every 1/camera_hz at the sub-step nearest its time, xs = αR(θ)f(q) + β,
 *    Gaussian centroid noise, rounded to whole pixels, invalid when out of the image; it
 *    reaches the torque loop at the first tick ≥ capture + latency_s.
 *
 * Noise: xoshiro256** with Box–Muller normals, seeded from `sim.seed`.  vsctl's rig draws
 * from numpy's PCG64, so the two rigs see different noise realisations of the same model;
 * the torque loop's inputs are logged, so replay does not depend on it. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fw.h"

#define PENDING 64

typedef struct {
    uint64_t s[4];
    int have_spare;
    double spare;
} rng;

typedef struct {
    vsrig_config c;
    double th1, th2, th3, th4, th5;
    double q[2], qd[2], z[2];
    long k;
    double dt, h, frame_period;
    rng cam_rng, torque_rng;
    long frame_no;
    double next_capture;
    vsrig_frame pending[PENDING];
    int p_head, p_len;
} simhal;

static uint64_t splitmix(uint64_t *x) {
    uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static void rng_seed(rng *r, uint64_t seed, uint64_t stream) {
    uint64_t x = seed * 0x100000001b3ULL + stream * 0x9e3779b97f4a7c15ULL + 1;
    for (int i = 0; i < 4; i++) r->s[i] = splitmix(&x);
    r->have_spare = 0;
}

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static uint64_t rng_next(rng *r) {
    uint64_t *s = r->s;
    uint64_t out = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0], s[3] ^= s[1], s[1] ^= s[2], s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return out;
}

static double rng_uniform(rng *r) {  /* (0, 1) */
    return ((double)(rng_next(r) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

static double rng_normal(rng *r) {
    if (r->have_spare) {
        r->have_spare = 0;
        return r->spare;
    }
    double u1 = rng_uniform(r), u2 = rng_uniform(r);
    double rad = sqrt(-2.0 * log(u1)), ang = 2.0 * 3.141592653589793 * u2;
    r->spare = rad * sin(ang);
    r->have_spare = 1;
    return rad * cos(ang);
}

static void substeps(simhal *s, double u1, double u2, int n) {
    const vsrig_config *c = &s->c;
    double q1 = s->q[0], q2 = s->q[1], w1 = s->qd[0], w2 = s->qd[1], z1 = s->z[0], z2 = s->z[1];
    double h = s->h;
    for (int i = 0; i < n; i++) {
        double f1 = fw_lugre(c->sigma0[0], c->sigma1[0], c->sigma2[0], c->fc[0], c->fs[0],
                             c->vs[0], z1, w1);
        double f2 = fw_lugre(c->sigma0[1], c->sigma1[1], c->sigma2[1], c->fc[1], c->fs[1],
                             c->vs[1], z2, w2);
        double c2 = cos(q2), hs = s->th2 * sin(q2);
        double h11 = s->th1 + 2.0 * s->th2 * c2, h12 = s->th3 + s->th2 * c2;
        double r1 = u1 - f1 + hs * w2 * w1 + hs * (w1 + w2) * w2;
        double r2 = u2 - f2 - hs * w1 * w1;
        if (c->vertical) {
            double c12 = cos(q1 + q2);
            r1 -= c->gravity * (s->th4 * cos(q1) + s->th5 * c12);
            r2 -= c->gravity * s->th5 * c12;
        }
        double det = h11 * s->th3 - h12 * h12;
        w1 += h * (s->th3 * r1 - h12 * r2) / det;
        w2 += h * (h11 * r2 - h12 * r1) / det;
        q1 += h * w1;
        q2 += h * w2;
        z1 = fw_bristle_step(c->sigma0[0], c->fc[0], c->fs[0], c->vs[0], z1, w1, h);
        z2 = fw_bristle_step(c->sigma0[1], c->fc[1], c->fs[1], c->vs[1], z2, w2, h);
    }
    s->q[0] = q1, s->q[1] = q2, s->qd[0] = w1, s->qd[1] = w2, s->z[0] = z1, s->z[1] = z2;
}

static void true_image(const simhal *s, double xs[2]) {
    double xb[2];
    fw_forward_kinematics(s->c.l[0], s->c.l[1], s->q, xb);
    fw_project(s->c.cam_alpha, s->c.cam_theta, s->c.cam_beta, xb, xs);
}

static void capture(simhal *s) {
    double xs_true[2], noise[2] = {0.0, 0.0};
    true_image(s, xs_true);
    if (s->c.pixel_noise_px > 0) {
        noise[0] = s->c.pixel_noise_px * rng_normal(&s->cam_rng);
        noise[1] = s->c.pixel_noise_px * rng_normal(&s->cam_rng);
    }
    vsrig_frame f;
    f.xs[0] = fw_round(xs_true[0] + noise[0]);
    f.xs[1] = fw_round(xs_true[1] + noise[1]);
    f.valid = f.xs[0] >= 0.0 && f.xs[0] <= s->c.width - 1 && f.xs[1] >= 0.0 &&
              f.xs[1] <= s->c.height - 1;
    if (!f.valid) f.xs[0] = f.xs[1] = -1.0;
    f.frame = (uint32_t)s->frame_no;
    f.t_capture = (double)s->frame_no * s->frame_period;
    f.tick = (uint32_t)fw_arrival_tick(f.t_capture, s->c.latency_s, s->c.control_hz);
    if (s->p_len < PENDING) {
        s->pending[(s->p_head + s->p_len) % PENDING] = f;
        s->p_len++;
    }
    s->frame_no++;
    s->next_capture = (double)s->frame_no * s->frame_period;
}

static void read_encoders(vsrig_hal *hal, int32_t counts[2]) {
    simhal *s = hal->impl;
    counts[0] = (int32_t)fw_encoder_counts(s->q[0], s->c.cpr);
    counts[1] = (int32_t)fw_encoder_counts(s->q[1], s->c.cpr);
}

static void write_dac(vsrig_hal *hal, const int32_t codes[2]) {
    simhal *s = hal->impl;
    const vsrig_config *c = &s->c;
    double tau[2] = {fw_dac_torque(c, 0, codes[0]), fw_dac_torque(c, 1, codes[1])};
    double n1 = rng_normal(&s->torque_rng), n2 = rng_normal(&s->torque_rng);
    double u1 = tau[0] + (c->cogging_nm[0] * sin(c->cogging_cycles[0] * s->q[0]) +
                          c->torque_noise_nm[0] * n1);
    double u2 = tau[1] + (c->cogging_nm[1] * sin(c->cogging_cycles[1] * s->q[1]) +
                          c->torque_noise_nm[1] * n2);
    double t = (double)s->k * s->dt;
    int n_sub = c->substeps;
    long i_cap = (long)ceil((s->next_capture - t) / s->h - 0.5);
    if (i_cap < n_sub) {
        if (i_cap < 0) i_cap = 0;
        substeps(s, u1, u2, (int)i_cap);
        capture(s);
        substeps(s, u1, u2, n_sub - (int)i_cap);
    } else {
        substeps(s, u1, u2, n_sub);
    }
    s->k++;
}

static int get_frame(vsrig_hal *hal, uint32_t tick, vsrig_frame *out) {
    simhal *s = hal->impl;
    if (s->p_len == 0 || s->pending[s->p_head].tick > tick) return 0;
    *out = s->pending[s->p_head];
    s->p_head = (s->p_head + 1) % PENDING;
    s->p_len--;
    return 1;
}

static int leftover_frame(vsrig_hal *hal, vsrig_frame *out) {
    simhal *s = hal->impl;
    if (s->p_len == 0) return 0;
    *out = s->pending[s->p_head];
    s->p_head = (s->p_head + 1) % PENDING;
    s->p_len--;
    return 1;
}

static void truth(vsrig_hal *hal, double q[2], double qd[2], double z[2], double xs[2]) {
    simhal *s = hal->impl;
    for (int j = 0; j < 2; j++) q[j] = s->q[j], qd[j] = s->qd[j], z[j] = s->z[j];
    true_image(s, xs);
}

vsrig_hal *vsrig_sim_hal_new(const vsrig_config *c) {
    vsrig_hal *hal = calloc(1, sizeof *hal);
    simhal *s = calloc(1, sizeof *s);
    if (hal == NULL || s == NULL) {
        free(hal), free(s);
        return NULL;
    }
    s->c = *c;
    s->c.json = NULL;
    const double *m = c->m, *l = c->l, *lc = c->lc, *in = c->inertia;
    s->th1 = in[0] + in[1] + m[0] * lc[0] * lc[0] + m[1] * (l[0] * l[0] + lc[1] * lc[1]);
    s->th2 = m[1] * l[0] * lc[1];
    s->th3 = in[1] + m[1] * lc[1] * lc[1];
    s->th4 = m[0] * lc[0] + m[1] * l[0];
    s->th5 = m[1] * lc[1];
    s->q[0] = c->q0[0], s->q[1] = c->q0[1];
    s->dt = 1.0 / c->control_hz;
    s->h = s->dt / c->substeps;
    s->frame_period = 1.0 / c->camera_hz;
    rng_seed(&s->cam_rng, (uint64_t)c->seed, 0);
    rng_seed(&s->torque_rng, (uint64_t)c->seed, 1);
    hal->impl = s;
    hal->read_encoders = read_encoders;
    hal->write_dac = write_dac;
    hal->get_frame = get_frame;
    hal->truth = truth;
    hal->leftover_frame = leftover_frame;
    return hal;
}

void vsrig_sim_hal_free(vsrig_hal *h) {
    if (h == NULL) return;
    free(h->impl);
    free(h);
}
