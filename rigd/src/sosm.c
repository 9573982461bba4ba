/* The paper's controller, a second implementation: PD initialisation, then the adaptive
 * second-order sliding-mode visual servo of Theorem 1 (sosm) or Theorem 2 (sosm-friction),
 * as vsctl/control/sosm.py computes it (docs/controller.md) — the same operations in the same
 * order, so that `vsctl replay` of a log of this firmware reproduces its torques.
 *
 *   Ss = Δẋs + αΔxs, Ssd = Ss(t0)e^{−κs(t−t0)}, Ssδ = Ss − Ssd
 *   ẋr = ẋsd − αΔxs + Ssd − γs1∫Ssδ − γs2∫sign(Ssδ)                 (eq. 14)
 *   ẍr = ẍsd − αΔẋs + Ṡsd − γs1 Ssδ − γs2 tanh(vs Ssδ)              (eq. 22)
 *   q̇r = Ĵ⁻¹R̂ᵀẋr/α̂ (eq. 16), q̈r = Ĵ⁻¹(R̂ᵀẍr/α̂ − dĴ/dt q̇r), Ŝq = q̇ − q̇r (eq. 17)
 *   τ = −Kd Ŝq + Y Θ̂ (eq. 25/43), Yf per joint [|q̇i| tanh(ξf Ŝq,i), tanh(ξf Ŝq,i)] (eq. 39)
 *   Θ̂ ← Θ̂ − dt Γ Yᵀ Ŝq (eq. 26/44), or the normalized / σ-modification laws.
 * Allocation-free and bounded: it runs on the real-time side. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fw.h"

static void cartesian(const fw_sosm_params *p, double tt, double x[2], double xd[2],
                      double xdd[2]) {
    double ph = p->omega * tt;
    double co = cos(ph), si = sin(ph);
    double r = p->radius, w = p->omega;
    x[0] = p->cx + r * co, x[1] = p->cy + r * si;
    xd[0] = -r * w * si, xd[1] = r * w * co;
    xdd[0] = -r * w * w * co, xdd[1] = -r * w * w * si;
}

static void desired_image(const fw_sosm_params *p, double t, double xsd[2], double xsd_dot[2],
                          double xsd_ddot[2]) {
    double x[2], xd[2], xdd[2];
    if (t < p->t0) {
        cartesian(p, 0.0, x, xd, xdd);
        fw_project(p->cam_alpha, p->cam_theta, p->cam_beta, x, xsd);
        xsd_dot[0] = xsd_dot[1] = xsd_ddot[0] = xsd_ddot[1] = 0.0;
        return;
    }
    cartesian(p, t - p->t0, x, xd, xdd);
    fw_project(p->cam_alpha, p->cam_theta, p->cam_beta, x, xsd);
    fw_image_velocity(p->cam_alpha, p->cam_theta, xd, xsd_dot);
    fw_image_velocity(p->cam_alpha, p->cam_theta, xdd, xsd_ddot);
}

int fw_sosm_params_from(const vsrig_config *c, fw_sosm_params *p, char *err, size_t errlen) {
    memset(p, 0, sizeof *p);
    p->friction = c->friction;
    p->vertical = c->vertical;
    p->gravity = c->gravity;
    p->dt = 1.0 / c->control_hz;
    for (int j = 0; j < 2; j++) {
        p->kd[j] = c->kd[j], p->gamma_s1[j] = c->gamma_s1[j], p->gamma_s2[j] = c->gamma_s2[j];
        p->alpha[j] = c->alpha[j], p->kappa_s[j] = c->kappa_s[j];
        p->l_hat[j] = c->est_l[j], p->pd_kp[j] = c->pd_kp[j], p->pd_kv[j] = c->pd_kv[j];
        p->cam_beta[j] = c->task_beta[j];
    }
    int nr = c->vertical ? 5 : 3;
    p->n_rigid = nr;
    int n = 0;
    for (int i = 0; i < nr; i++) p->gamma[n++] = c->n_gamma == 1 ? c->gamma[0] : c->gamma[i];
    p->viscous = c->friction && c->viscous;
    if (c->friction)
        for (int i = 0; i < 4; i++)
            p->gamma[n++] = c->n_gamma_f == 1 ? c->gamma_f[0] : c->gamma_f[i];
    if (p->viscous)
        for (int i = 0; i < 2; i++)
            p->gamma[n++] = c->n_gamma_v == 1 ? c->gamma_v[0] : c->gamma_v[i];
    p->n_theta = n;
    p->law = c->law;
    p->nu = c->adaptation_nu;
    p->leak = c->adaptation_sigma;
    p->tanh_slope = c->tanh_slope;
    p->xi_f = c->xi_f;
    p->flow = c->flow;
    p->predict = c->predict;
    p->cal_forget = 1.0 - 1.0 / (c->calibration_memory_s * c->camera_hz);
    p->cal_p0 = c->calibration_p0;
    p->cal_min_px = c->calibration_min_px;
    p->alpha_hat = c->est_alpha;
    p->theta_hat = c->est_theta;
    p->cos_hat = cos(c->est_theta);
    p->sin_hat = sin(c->est_theta);
    p->cx = c->center[0], p->cy = c->center[1];
    p->radius = c->radius, p->omega = c->omega, p->t0 = c->pd_init_s;
    p->cam_alpha = c->task_alpha, p->cam_theta = c->task_theta;  /* [task_camera] */
    double x[2], xd[2], xdd[2];
    cartesian(p, 0.0, x, xd, xdd);
    if (fw_inverse_kinematics(c->est_l[0], c->est_l[1], x, 1.0, p->q_start) != 0) {
        snprintf(err, errlen, "point (%.3f, %.3f) m is out of the arm's reach", x[0], x[1]);
        return -1;
    }
    p->pd_ramp_s = c->pd_ramp_fraction * c->pd_init_s;
    return 0;
}

void fw_sosm_init(const fw_sosm_params *p, fw_sosm_state *s) {
    memset(s, 0, sizeof *s);
    s->cal_m[0] = 1.0, s->cal_m[3] = 1.0;
    s->cal_p[0] = p->cal_p0, s->cal_p[2] = p->cal_p0;
}

static void image_of(const fw_sosm_params *p, const double q[2], double out[2]) {
    double xy[2];
    fw_forward_kinematics(p->l_hat[0], p->l_hat[1], q, xy);
    double a = p->alpha_hat, c = p->cos_hat, s = p->sin_hat;
    out[0] = a * (c * xy[0] - s * xy[1]);
    out[1] = a * (s * xy[0] + c * xy[1]);
}

static void rls_update(double m[4], double pp[3], const double r[2], const double d[2],
                       double lam) {
    double p11 = pp[0], p12 = pp[1], p22 = pp[2];
    double pr0 = p11 * r[0] + p12 * r[1], pr1 = p12 * r[0] + p22 * r[1];
    double den = lam + r[0] * pr0 + r[1] * pr1;
    double k0 = pr0 / den, k1 = pr1 / den;
    double e0 = d[0] - (m[0] * r[0] + m[1] * r[1]);
    double e1 = d[1] - (m[2] * r[0] + m[3] * r[1]);
    double m0 = m[0] + k0 * e0, m1 = m[1] + k1 * e0, m2 = m[2] + k0 * e1, m3 = m[3] + k1 * e1;
    m[0] = m0, m[1] = m1, m[2] = m2, m[3] = m3;
    pp[0] = (p11 - k0 * pr0) / lam;
    pp[1] = (p12 - k0 * pr1) / lam;
    pp[2] = (p22 - k1 * pr1) / lam;
}

static void take_frame(const fw_sosm_params *p, fw_sosm_state *s, const fw_frame_in *f) {
    if (f == NULL || !f->valid) return;
    double flow[2] = {0.0, 0.0}, p_new[2];
    image_of(p, f->q_capture, p_new);
    if (s->have_frame && f->t_capture > s->frame_t) {
        double dtf = f->t_capture - s->frame_t;
        double d[2] = {f->xs[0] - s->frame_xs[0], f->xs[1] - s->frame_xs[1]};
        flow[0] = d[0] / dtf, flow[1] = d[1] / dtf;
        double r[2] = {p_new[0] - s->frame_p[0], p_new[1] - s->frame_p[1]};
        if (p->flow == FLOW_CALIBRATED &&
            r[0] * r[0] + r[1] * r[1] >= p->cal_min_px * p->cal_min_px)
            rls_update(s->cal_m, s->cal_p, r, d, p->cal_forget);
    }
    s->have_frame = 1;
    s->frame_xs[0] = f->xs[0], s->frame_xs[1] = f->xs[1];
    s->frame_t = f->t_capture;
    s->frame_p[0] = p_new[0], s->frame_p[1] = p_new[1];
    s->frame_flow[0] = flow[0], s->frame_flow[1] = flow[1];
}

static double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

static void set2(double dst[2], const double src[2]) { dst[0] = src[0], dst[1] = src[1]; }

static void pd_init(const fw_sosm_params *p, const fw_sosm_state *s, double t,
                    const double q[2], const double qd[2], double tau[2]) {
    double sr = p->pd_ramp_s > 0 ? t / p->pd_ramp_s : 1.0;
    double x = sr > 0.0 ? sr : 0.0;
    double blend, rate;
    if (x >= 1.0) {
        blend = 1.0, rate = 0.0;
    } else {
        blend = pow(x, 3.0) * (10.0 - 15.0 * x + 6.0 * x * x);
        rate = 30.0 * x * x * pow(1.0 - x, 2.0);
    }
    rate = p->pd_ramp_s > 0 ? rate / p->pd_ramp_s : 0.0;
    for (int j = 0; j < 2; j++) {
        double span = p->q_start[j] - s->q_init[j];
        double q_ref = s->q_init[j] + span * blend;
        double qd_ref = span * rate;
        tau[j] = p->pd_kp[j] * (q_ref - q[j]) + p->pd_kv[j] * (qd_ref - qd[j]);
    }
}

static void adapt(const fw_sosm_params *p, double *theta, const double *row1,
                  const double *row2, const double sq[2]) {
    double dt = p->dt;
    int n = p->n_theta;
    if (p->law == LAW_GRADIENT) {
        for (int i = 0; i < n; i++)
            theta[i] = theta[i] - dt * p->gamma[i] * (row1[i] * sq[0] + row2[i] * sq[1]);
    } else if (p->law == LAW_NORMALIZED) {
        double norm2 = 0.0;
        for (int i = 0; i < n; i++) norm2 += row1[i] * row1[i] + row2[i] * row2[i];
        double scale = 1.0 / (1.0 + p->nu * norm2);
        for (int i = 0; i < n; i++)
            theta[i] = theta[i] - dt * p->gamma[i] * scale * (row1[i] * sq[0] + row2[i] * sq[1]);
    } else {
        for (int i = 0; i < n; i++)
            theta[i] = theta[i] - dt * (p->gamma[i] * (row1[i] * sq[0] + row2[i] * sq[1]) +
                                        p->leak * theta[i]);
    }
}

void fw_sosm_step(const fw_sosm_params *p, fw_sosm_state *s, double t, const double q[2],
                  const double qd[2], const fw_frame_in *frame, double tau[2],
                  vsrig_state *st) {
    if (!s->have_q_init) {
        s->have_q_init = 1;
        set2(s->q_init, q);
    }
    take_frame(p, s, frame);
    double xsd[2], xsd_dot[2], xsd_ddot[2];
    desired_image(p, t, xsd, xsd_dot, xsd_ddot);

    /* estimated kinematics at this tick */
    double l1 = p->l_hat[0], l2 = p->l_hat[1];
    double s1 = sin(q[0]), c1 = cos(q[0]);
    double s12 = sin(q[0] + q[1]), c12 = cos(q[0] + q[1]);
    double a1c = l1 * c1, a2c = l2 * c12, a1s = l1 * s1, a2s = l2 * s12;
    double x = a1c + a2c, y = a1s + a2s;
    double a_hat = p->alpha_hat, c_hat = p->cos_hat, s_hat = p->sin_hat;
    double image[2] = {a_hat * (c_hat * x - s_hat * y), a_hat * (s_hat * x + c_hat * y)};
    double j11 = -a1s - a2s, j12 = -a2s, j21 = a1c + a2c, j22 = a2c;
    double w1 = qd[0], w12 = qd[0] + qd[1];

    double xb1 = j11 * qd[0] + j12 * qd[1];
    double xb2 = j21 * qd[0] + j22 * qd[1];
    double flow_jac[2] = {a_hat * (c_hat * xb1 - s_hat * xb2),
                          a_hat * (s_hat * xb1 + c_hat * xb2)};
    const double *m = s->cal_m;
    if (p->flow == FLOW_CALIBRATED) {
        double f0 = m[0] * flow_jac[0] + m[1] * flow_jac[1];
        double f1 = m[2] * flow_jac[0] + m[3] * flow_jac[1];
        flow_jac[0] = f0, flow_jac[1] = f1;
    }
    double xs_hat[2], xs_dot[2];
    if (!s->have_frame) {
        xs_hat[0] = xs_hat[1] = NAN;
        set2(xs_dot, flow_jac);
    } else {
        if (p->predict) {
            double dp[2] = {image[0] - s->frame_p[0], image[1] - s->frame_p[1]};
            if (p->flow == FLOW_CALIBRATED) {
                double d0 = m[0] * dp[0] + m[1] * dp[1];
                double d1 = m[2] * dp[0] + m[3] * dp[1];
                dp[0] = d0, dp[1] = d1;
            }
            xs_hat[0] = s->frame_xs[0] + dp[0];
            xs_hat[1] = s->frame_xs[1] + dp[1];
        } else {
            set2(xs_hat, s->frame_xs);
        }
        if (p->flow == FLOW_FRAME_DIFFERENCE)
            set2(xs_dot, s->frame_flow);
        else
            set2(xs_dot, flow_jac);
    }
    set2(st->xsd, xsd);
    set2(st->xsd_dot, xsd_dot);
    set2(st->xs_hat, xs_hat);
    set2(st->xs_dot_hat, xs_dot);

    if (t < p->t0 || !s->have_frame) {
        pd_init(p, s, t, q, qd, tau);
        st->mode = "pd-init";
        st->s_sdelta[0] = st->s_sdelta[1] = st->sq_hat[0] = st->sq_hat[1] = 0.0;
        st->xr_dot[0] = st->xr_dot[1] = 0.0;
        st->n_theta = p->n_theta;
        for (int i = 0; i < p->n_theta; i++) st->theta_hat[i] = s->theta[i];
        return;
    }

    double a1 = p->alpha[0], a2 = p->alpha[1];
    double dx[2] = {xs_hat[0] - xsd[0], xs_hat[1] - xsd[1]};
    double dxd[2] = {xs_dot[0] - xsd_dot[0], xs_dot[1] - xsd_dot[1]};
    double ss[2] = {dxd[0] + a1 * dx[0], dxd[1] + a2 * dx[1]};
    if (!s->servo) {
        s->servo = 1;
        set2(s->ss0, ss);
    }
    double tt = t - p->t0;
    double ssd[2] = {s->ss0[0] * exp(-p->kappa_s[0] * tt), s->ss0[1] * exp(-p->kappa_s[1] * tt)};
    double ssd_dot[2] = {-p->kappa_s[0] * ssd[0], -p->kappa_s[1] * ssd[1]};
    double sd[2] = {ss[0] - ssd[0], ss[1] - ssd[1]};
    double dt = p->dt;
    s->int_s[0] = s->int_s[0] + sd[0] * dt;
    s->int_s[1] = s->int_s[1] + sd[1] * dt;
    s->int_sign[0] = s->int_sign[0] + sign(sd[0]) * dt;
    s->int_sign[1] = s->int_sign[1] + sign(sd[1]) * dt;
    double g1 = p->gamma_s1[0], g2 = p->gamma_s1[1];
    double k1 = p->gamma_s2[0], k2 = p->gamma_s2[1];
    double xr_dot[2] = {
        xsd_dot[0] - a1 * dx[0] + ssd[0] - g1 * s->int_s[0] - k1 * s->int_sign[0],
        xsd_dot[1] - a2 * dx[1] + ssd[1] - g2 * s->int_s[1] - k2 * s->int_sign[1]};
    double vs = p->tanh_slope;
    double xr_ddot[2] = {
        xsd_ddot[0] - a1 * dxd[0] + ssd_dot[0] - g1 * sd[0] - k1 * tanh(vs * sd[0]),
        xsd_ddot[1] - a2 * dxd[1] + ssd_dot[1] - g2 * sd[1] - k2 * tanh(vs * sd[1])};

    double det = j11 * j22 - j12 * j21;
    double i11 = j22 / det, i12 = -j12 / det, i21 = -j21 / det, i22 = j11 / det;
    double u1 = (c_hat * xr_dot[0] + s_hat * xr_dot[1]) / a_hat;
    double u2 = (-s_hat * xr_dot[0] + c_hat * xr_dot[1]) / a_hat;
    double qr_dot[2] = {i11 * u1 + i12 * u2, i21 * u1 + i22 * u2};
    double jd1 = -(a1c * w1 + a2c * w12) * qr_dot[0] - a2c * w12 * qr_dot[1];
    double jd2 = -(a1s * w1 + a2s * w12) * qr_dot[0] - a2s * w12 * qr_dot[1];
    u1 = (c_hat * xr_ddot[0] + s_hat * xr_ddot[1]) / a_hat - jd1;
    u2 = (-s_hat * xr_ddot[0] + c_hat * xr_ddot[1]) / a_hat - jd2;
    double qr_ddot[2] = {i11 * u1 + i12 * u2, i21 * u1 + i22 * u2};
    double sq[2] = {qd[0] - qr_dot[0], qd[1] - qr_dot[1]};

    /* Y = [Yr(q, q̇, q̇r, q̈r) (eq. 4), Yf (eq. 39), Yv] */
    double row1[VSRIG_MAX_THETA], row2[VSRIG_MAX_THETA];
    double c2 = cos(q[1]), s2 = sin(q[1]);
    const double *v = qr_dot, *a = qr_ddot;
    int n = 0;
    row1[n] = a[0], row2[n++] = 0.0;
    row1[n] = c2 * (2.0 * a[0] + a[1]) - s2 * (qd[1] * v[0] + (qd[0] + qd[1]) * v[1]);
    row2[n++] = c2 * a[0] + s2 * qd[0] * v[0];
    row1[n] = a[1], row2[n++] = a[0] + a[1];
    if (p->vertical) {
        double cc1 = cos(q[0]), cc12 = cos(q[0] + q[1]);
        row1[n] = p->gravity * cc1, row2[n++] = 0.0;
        row1[n] = p->gravity * cc12, row2[n++] = p->gravity * cc12;
    }
    if (p->friction) {
        double t1 = tanh(p->xi_f * sq[0]), t2 = tanh(p->xi_f * sq[1]);
        row1[n] = fabs(qd[0]) * t1, row2[n++] = 0.0;
        row1[n] = t1, row2[n++] = 0.0;
        row1[n] = 0.0, row2[n++] = fabs(qd[1]) * t2;
        row1[n] = 0.0, row2[n++] = t2;
    }
    if (p->viscous) {
        row1[n] = qr_dot[0], row2[n++] = 0.0;
        row1[n] = 0.0, row2[n++] = qr_dot[1];
    }
    double tau1 = -p->kd[0] * sq[0], tau2 = -p->kd[1] * sq[1];
    for (int i = 0; i < p->n_theta; i++) {
        tau1 += row1[i] * s->theta[i];
        tau2 += row2[i] * s->theta[i];
    }
    tau[0] = tau1, tau[1] = tau2;
    adapt(p, s->theta, row1, row2, sq);

    st->mode = "visual-servo";
    set2(st->s_sdelta, sd);
    set2(st->sq_hat, sq);
    set2(st->xr_dot, xr_dot);
    st->n_theta = p->n_theta;
    for (int i = 0; i < p->n_theta; i++) st->theta_hat[i] = s->theta[i];
}
