/* Joint-space experiments of the reference firmware: the friction sweep's plan and the PID
 * that tracks it, as vsctl/control/experiments.py builds them (docs/friction.md).  References
 * are velocity segments v(τ) = v0 + (v1 − v0)(1 − cos πτ/T)/2 + (d/T)(1 − cos 2πτ/T) with
 * closed-form integrals. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fw.h"

#define FW_PI 3.141592653589793

static double seg_velocity(const fw_segment *s, double tau) {
    double T = s->duration;
    return s->v0 + (s->v1 - s->v0) * (1 - cos(FW_PI * tau / T)) / 2 +
           (s->span / T) * (1 - cos(2 * FW_PI * tau / T));
}

static double seg_displacement(const fw_segment *s, double tau) {
    double T = s->duration;
    return s->v0 * tau + (s->v1 - s->v0) / 2 * (tau - T / FW_PI * sin(FW_PI * tau / T)) +
           (s->span / T) * (tau - T / (2 * FW_PI) * sin(2 * FW_PI * tau / T));
}

static void ref_build(fw_joint_ref *r, double q_start) {
    r->q_start = q_start;
    double q = q_start;
    for (int i = 0; i < r->n; i++) {
        r->q_at[i] = q;
        r->starts[i] = r->seg[i].t0;
        q += seg_displacement(&r->seg[i], r->seg[i].duration);
    }
}

void fw_joint_ref_at(const fw_joint_ref *r, double t, double *q, double *qd) {
    /* bisect_right(starts, t) - 1 */
    int lo = 0, hi = r->n;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (t < r->starts[mid]) hi = mid;
        else lo = mid + 1;
    }
    int i = lo - 1;
    if (i < 0) {
        *q = r->q_start, *qd = 0.0;
        return;
    }
    const fw_segment *s = &r->seg[i];
    double tau = t - s->t0 < s->duration ? t - s->t0 : s->duration;
    if (t - s->t0 > s->duration) {
        *q = r->q_at[i] + seg_displacement(s, s->duration);
        *qd = seg_velocity(s, s->duration);
        return;
    }
    *q = r->q_at[i] + seg_displacement(s, tau);
    *qd = seg_velocity(s, tau);
}

int fw_move(const vsrig_config *c, int j, double t0, double span, fw_segment *out, char *err,
            size_t errlen) {
    double peak = 2 * fabs(span) / c->move_s;
    if (peak > c->qd_max[j]) {
        snprintf(err, errlen, "experiments.move_s = %g s: joint %d's move of %.3g rad would "
                 "reach %.3g rad/s, above robot.qd_max = %g rad/s (the rig's speed stop would "
                 "end the trial); lengthen experiments.move_s to at least %.2f s", c->move_s,
                 j + 1, fabs(span), peak, c->qd_max[j], 2 * fabs(span) / c->qd_max[j]);
        return -1;
    }
    *out = (fw_segment){t0, c->move_s, 0.0, 0.0, span};
    return 0;
}

static int push(fw_joint_ref *r, fw_segment s) {
    if (r->n >= FW_MAX_SEGMENTS) return -1;
    r->seg[r->n++] = s;
    return 0;
}

int fw_friction_sweep_plan(const vsrig_config *c, const double q0[2], fw_sweep_plan *plan,
                           char *err, size_t errlen) {
    memset(plan, 0, sizeof *plan);
    double delta = 2 * FW_PI / c->cpr;
    double th1 = c->inertia[0] + c->inertia[1] + c->m[0] * pow(c->lc[0], 2) +
                 c->m[1] * (pow(c->l[0], 2) + pow(c->lc[1], 2));
    double th2 = c->m[1] * c->l[0] * c->lc[1];
    double th3 = c->inertia[1] + c->m[1] * pow(c->lc[1], 2);
    double share = c->transition_torque_share;
    double a_max[2] = {share * c->tau_max[0] / (th1 + 2 * th2), share * c->tau_max[1] / th3};
    double move_s = c->move_s, settle_s = c->settle_after_move_s;
    for (int j = 0; j < 2; j++) {
        fw_segment move;
        plan->refs[j].n = 0;
        if (fw_move(c, j, 0.0, c->sw_pose[j] - q0[j], &move, err, errlen)) return -1;
        push(&plan->refs[j], move);
    }
    double t = move_s + settle_s;
    for (int j = 0; j < 2; j++) {
        double v_lo = c->sw_v_min_factor * c->vs[j];
        double v_hi = c->sw_v_max_fraction * c->qd_max[j];
        if (v_lo >= v_hi) {
            snprintf(err, errlen, "experiments.friction_sweep: lowest speed %.3g rad/s is not "
                     "below the highest %.3g rad/s for joint %d", v_lo, v_hi, j + 1);
            return -1;
        }
        int n = c->sw_speeds;
        double v_prev = 0.0;
        fw_joint_ref *r = &plan->refs[j];
        for (int i = 0; i < n; i++) {
            double v = v_lo * pow(v_hi / v_lo, (double)i / (n - 1));
            for (int sgn = 0; sgn < 2; sgn++) {
                double signed_v = sgn == 0 ? v : -v;
                double blend = FW_PI / 2 * fabs(signed_v - v_prev) / a_max[j];
                if (c->sw_settle_s > blend) blend = c->sw_settle_s;
                if (push(r, (fw_segment){t, blend, v_prev, signed_v, 0.0})) goto full;
                t += blend;
                double hold = c->sw_min_counts * delta / v;
                if (c->sw_hold_s > hold) hold = c->sw_hold_s;
                if (push(r, (fw_segment){t, hold, signed_v, signed_v, 0.0})) goto full;
                if (plan->n_plateaus >= FW_MAX_PLATEAUS) goto full;
                plan->plateaus[plan->n_plateaus++] = (fw_plateau){j + 1, signed_v, t, t + hold};
                t += hold;
                v_prev = signed_v;
            }
        }
        double blend = FW_PI / 2 * fabs(v_prev) / a_max[j];
        if (c->sw_settle_s > blend) blend = c->sw_settle_s;
        if (push(r, (fw_segment){t, blend, v_prev, 0.0, 0.0})) goto full;
        t += blend + settle_s;
        ref_build(r, q0[j]);
        double q_end, qd_end;
        fw_joint_ref_at(r, t, &q_end, &qd_end);
        fw_segment back;
        if (fw_move(c, j, t, c->sw_pose[j] - q_end, &back, err, errlen)) return -1;
        if (push(r, back)) goto full;
        t += move_s + settle_s;
    }
    for (int j = 0; j < 2; j++) {
        fw_joint_ref *r = &plan->refs[j];
        ref_build(r, q0[j]);
        double end = r->seg[r->n - 1].t0 + r->seg[r->n - 1].duration;
        double lo = r->q_start, hi = r->q_start, q, qd;
        for (double tt = 0.0; tt <= end; tt += 0.01) {
            fw_joint_ref_at(r, tt, &q, &qd);
            if (q < lo) lo = q;
            if (q > hi) hi = q;
        }
        if (lo < c->q_min[j] || hi > c->q_max[j]) {
            snprintf(err, errlen, "experiments.friction_sweep: joint %d would travel "
                     "[%.2f, %.2f] rad, outside its limits [%g, %g]; lower v_max_fraction or "
                     "hold_s, or move the pose", j + 1, lo, hi, c->q_min[j], c->q_max[j]);
            return -1;
        }
    }
    plan->duration = t;
    return 0;
full:
    snprintf(err, errlen, "experiments.friction_sweep: more segments than this firmware "
             "holds (%d)", FW_MAX_SEGMENTS);
    return -1;
}

void fw_pid_step(const double kp[2], const double ki[2], const double kv[2],
                 const double i_limit[2], double integral[2], double dt,
                 const double q_ref[2], const double qd_ref[2], const double q[2],
                 const double qd[2], const int *active, double tau[2]) {
    for (int j = 0; j < 2; j++) {
        tau[j] = 0.0;
        if (active != NULL && !active[j]) continue;
        double e = q_ref[j] - q[j];
        if (ki[j] > 0) {
            integral[j] += e * dt;
            double lim = i_limit[j] / ki[j];
            if (integral[j] > lim) integral[j] = lim;
            if (integral[j] < -lim) integral[j] = -lim;
        }
        tau[j] = kp[j] * e + ki[j] * integral[j] + kv[j] * (qd_ref[j] - qd[j]);
    }
}

int fw_presliding_plan_of(const vsrig_config *c, const double q0[2], fw_presliding_plan *p,
                          char *err, size_t errlen) {
    memset(p, 0, sizeof *p);
    for (int j = 0; j < 2; j++) {
        fw_joint_ref *r = &p->refs[j];
        r->n = 1;
        if (fw_move(c, j, 0.0, c->sw_pose[j] - q0[j], &r->seg[0], err, errlen)) return -1;
        ref_build(r, q0[j]);
    }
    double t = c->move_s + c->settle_after_move_s;
    for (int j = 0; j < 2; j++) {
        t += c->ps_settle_s;
        double length = c->ps_cycles * c->ps_ramp_s;
        p->ramps[j] = (fw_ramp){j + 1, t, t + length, c->ps_peak_fraction * c->fs[j]};
        t += length;
    }
    p->ramp_s = c->ps_ramp_s;
    p->duration = t + c->ps_settle_s;
    return 0;
}

int fw_presliding_torque(const fw_presliding_plan *p, double t, double *tau) {
    for (int i = 0; i < 2; i++) {
        const fw_ramp *r = &p->ramps[i];
        if (r->t_start <= t && t < r->t_end) {
            double phase = fmod((t - r->t_start) / p->ramp_s, 1.0);
            double tri = phase < 0.25 ? 4 * phase
                                      : (phase < 0.75 ? 2 - 4 * phase : 4 * phase - 4);
            *tau = r->peak_nm * tri;
            return r->joint - 1;
        }
    }
    return -1;
}
