/* The reference firmware: what runs in the rig's 1 kHz torque loop, tick by tick, on any HAL —
 * the rig's velocity estimate, the controller of the experiment (visual servo: PD
 * initialisation then Theorem 1 or 2; friction sweep and pd-hold: joint PID on the plan's
 * references), torque saturation and the DAC, the joint-limit stop, and every sample
 * published to the daemon.  vsrig_firmware_tick allocates nothing, takes no lock and makes no
 * system call (the HAL's own calls aside). */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fw.h"
#include "internal.h"

#define QHIST 4096

enum { EX_VISUAL_SERVO = 0, EX_FRICTION_SWEEP, EX_PRESLIDING, EX_PD_HOLD };
static const char *const EXPERIMENTS[] = {"visual-servo", "friction-sweep", "presliding",
                                          "pd-hold"};

struct vsrig_firmware {
    vsrig_config c;
    int experiment;
    double duration, dt;
    long ticks;
    fw_filter filt;
    fw_filter_state fstate;
    fw_sosm_params sp;
    fw_sosm_state ss;
    fw_sweep_plan *plan;      /* friction sweep */
    fw_joint_ref *hold;       /* pd-hold: two references */
    fw_presliding_plan *ramps; /* presliding */
    int active_ramp;          /* joint index of the ramp running, -1 none */
    double integral[2], i_limit[2];
    int next_plateau;
    double qh[QHIST][2];
    int invalid, saturated;
    double last_t;
};

vsrig_firmware *vsrig_firmware_new(const vsrig_config *c, const char *experiment,
                                   double duration_s, char *err, size_t errlen) {
    int ex = -1;
    for (int i = 0; i < 4; i++)
        if (strcmp(experiment, EXPERIMENTS[i]) == 0) ex = i;
    if (ex < 0) {
        snprintf(err, errlen, "experiment '%.40s': expected one of visual-servo, "
                 "friction-sweep, presliding, pd-hold", experiment);
        return NULL;
    }
    double frame_period = 1.0 / c->camera_hz;
    if (round((c->latency_s + 2 * frame_period) * c->control_hz) + 4 > QHIST) {
        snprintf(err, errlen, "camera.latency_s %g: the firmware keeps %d ticks of encoder "
                 "history for the image prediction", c->latency_s, QHIST);
        return NULL;
    }
    vsrig_firmware *fw = calloc(1, sizeof *fw);
    if (fw == NULL) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    fw->c = *c;
    fw->c.json = NULL;
    fw->experiment = ex;
    fw->dt = 1.0 / c->control_hz;
    if (fw_butterworth(c->vf_order, c->vf_cutoff_hz, c->control_hz, &fw->filt) != 0) {
        snprintf(err, errlen, "velocity_filter: order %d at %g Hz cannot be designed",
                 c->vf_order, c->vf_cutoff_hz);
        vsrig_firmware_free(fw);
        return NULL;
    }
    double q0[2];
    fw_measured_start(c, q0);
    double planned = 0.0;
    if (ex == EX_VISUAL_SERVO) {
        if (fw_sosm_params_from(c, &fw->sp, err, errlen) != 0) {
            vsrig_firmware_free(fw);
            return NULL;
        }
        fw_sosm_init(&fw->sp, &fw->ss);
        planned = c->traj_duration_s;
    } else if (ex == EX_FRICTION_SWEEP) {
        fw->plan = malloc(sizeof *fw->plan);
        if (fw->plan == NULL || fw_friction_sweep_plan(c, q0, fw->plan, err, errlen) != 0) {
            vsrig_firmware_free(fw);
            return NULL;
        }
        for (int j = 0; j < 2; j++) fw->i_limit[j] = c->integral_limit_share * c->tau_max[j];
        planned = fw->plan->duration;
    } else if (ex == EX_PRESLIDING) {
        fw->ramps = malloc(sizeof *fw->ramps);
        if (fw->ramps == NULL || fw_presliding_plan_of(c, q0, fw->ramps, err, errlen) != 0) {
            vsrig_firmware_free(fw);
            return NULL;
        }
        for (int j = 0; j < 2; j++) fw->i_limit[j] = c->integral_limit_share * c->tau_max[j];
        fw->active_ramp = -1;
        planned = fw->ramps->duration;
    } else {
        fw->hold = calloc(2, sizeof *fw->hold);
        if (fw->hold == NULL) {
            vsrig_firmware_free(fw);
            return NULL;
        }
        for (int j = 0; j < 2; j++) {
            fw->hold[j].n = 1;
            if (fw_move(c, j, 0.0, c->hold_pose[j] - q0[j], &fw->hold[j].seg[0], err, errlen)) {
                vsrig_firmware_free(fw);
                return NULL;
            }
            fw->hold[j].q_start = q0[j];
            fw->hold[j].starts[0] = 0.0;
            fw->hold[j].q_at[0] = q0[j];
        }
        planned = c->hold_duration_s;
    }
    fw->duration = duration_s > 0 ? duration_s : planned;
    fw->ticks = (long)fw_round(fw->duration * c->control_hz);
    return fw;
}

void vsrig_firmware_free(vsrig_firmware *fw) {
    if (fw == NULL) return;
    free(fw->plan);
    free(fw->hold);
    free(fw->ramps);
    free(fw);
}

long vsrig_firmware_ticks(const vsrig_firmware *fw) { return fw->ticks; }
double vsrig_firmware_duration(const vsrig_firmware *fw) { return fw->duration; }
int vsrig_firmware_publishes_state(const vsrig_firmware *fw) {
    return fw->experiment == EX_VISUAL_SERVO;
}

char *vsrig_firmware_params_json(const vsrig_firmware *fw) {
    const vsrig_config *c = &fw->c;
    cJSON *o = cJSON_CreateObject();
    if (fw->experiment == EX_VISUAL_SERVO) {
        cJSON *t = cJSON_AddObjectToObject(o, "trajectory");
        cJSON_AddStringToObject(t, "kind", "circle");
        cJSON_AddItemToObject(t, "center", cJSON_CreateDoubleArray(c->center, 2));
        cJSON_AddNumberToObject(t, "radius", c->radius);
        cJSON_AddNumberToObject(t, "omega", c->omega);
        cJSON_AddNumberToObject(t, "pd_init_s", c->pd_init_s);
        cJSON_AddStringToObject(o, "controller", c->friction ? "sosm-friction" : "sosm");
    } else if (fw->experiment == EX_FRICTION_SWEEP) {
        cJSON *a = cJSON_AddArrayToObject(o, "plateaus");
        for (int i = 0; i < fw->plan->n_plateaus; i++) {
            const fw_plateau *p = &fw->plan->plateaus[i];
            cJSON *e = cJSON_CreateObject();
            cJSON_AddNumberToObject(e, "joint", p->joint);
            cJSON_AddNumberToObject(e, "velocity", p->velocity);
            cJSON_AddNumberToObject(e, "t_start", p->t_start);
            cJSON_AddNumberToObject(e, "t_end", p->t_end);
            cJSON_AddItemToArray(a, e);
        }
        cJSON_AddItemToObject(o, "pose", cJSON_CreateDoubleArray(c->sw_pose, 2));
    } else if (fw->experiment == EX_PRESLIDING) {
        cJSON *a = cJSON_AddArrayToObject(o, "ramps");
        for (int i = 0; i < 2; i++) {
            const fw_ramp *r = &fw->ramps->ramps[i];
            cJSON *e = cJSON_CreateObject();
            cJSON_AddNumberToObject(e, "joint", r->joint);
            cJSON_AddNumberToObject(e, "t_start", r->t_start);
            cJSON_AddNumberToObject(e, "t_end", r->t_end);
            cJSON_AddNumberToObject(e, "peak_nm", r->peak_nm);
            cJSON_AddItemToArray(a, e);
        }
        cJSON_AddNumberToObject(o, "ramp_s", fw->ramps->ramp_s);
    } else {
        cJSON_AddItemToObject(o, "pose", cJSON_CreateDoubleArray(c->hold_pose, 2));
    }
    cJSON_AddNumberToObject(o, "duration_s", fw->duration);
    vsrig_json_exact(o);
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return text;
}

static void zero_dac(vsrig_hal *hal) {
    const int32_t zero[2] = {0, 0};
    hal->write_dac(hal, zero);
}

int vsrig_firmware_tick(vsrig_firmware *fw, vsrig_hal *hal, vsrig_server *s, long k) {
    const vsrig_config *c = &fw->c;
    double t = (double)k * fw->dt;
    fw->last_t = t;
    int end = vsrig_rt_end_requested(s);
    if (end) {
        zero_dac(hal);
        return end;
    }
    vsrig_event ev;
    if (k == 0) {
        vsrig_event_init(&ev, 0.0, "info", "trial-start", "trial on the C reference firmware");
        vsrig_event_int(&ev, "ticks", fw->ticks);
        vsrig_event_str(&ev, "experiment", EXPERIMENTS[fw->experiment]);
        vsrig_publish_event(s, &ev);
    }
    int32_t counts[2];
    hal->read_encoders(hal, counts);
    double q[2] = {fw_counts_to_angle(counts[0], c->cpr), fw_counts_to_angle(counts[1], c->cpr)};
    double *slot = fw->qh[k % QHIST];
    slot[0] = q[0], slot[1] = q[1];
    double qd[2];
    fw_velocity_step(&fw->filt, &fw->fstate, q, qd);
    if (hal->truth != NULL) {
        double tq[2], tqd[2], tz[2], txs[2];
        hal->truth(hal, tq, tqd, tz, txs);
        vsrig_publish_truth(s, (uint32_t)k, t, tq, tqd, tz, txs);
    }
    fw_frame_in frame_in;
    int have_frame = 0;
    vsrig_frame f;
    while (hal->get_frame(hal, (uint32_t)k, &f)) {
        long k_cap = fw_capture_tick(f.t_capture, c->control_hz);
        if (k_cap > k) k_cap = k;
        if (k_cap < 0) k_cap = 0;
        if (k - k_cap >= QHIST) k_cap = k - QHIST + 1;
        const double *qc = fw->qh[k_cap % QHIST];
        frame_in = (fw_frame_in){{f.xs[0], f.xs[1]}, f.valid, f.t_capture, {qc[0], qc[1]}};
        have_frame = 1;
        vsrig_publish_camera(s, f.frame, f.t_capture, f.tick, f.xs, f.valid);
        if (!f.valid && !fw->invalid) {
            vsrig_event_init(&ev, t, "warning", "invalid-frame", "landmark not found in a frame");
            vsrig_event_int(&ev, "frame", f.frame);
            vsrig_publish_event(s, &ev);
        }
        fw->invalid = !f.valid;
    }

    double demand[2];
    vsrig_state st;
    if (fw->experiment == EX_VISUAL_SERVO) {
        fw_sosm_step(&fw->sp, &fw->ss, t, q, qd, have_frame ? &frame_in : NULL, demand, &st);
    } else if (fw->experiment == EX_FRICTION_SWEEP) {
        double qr[2], qdr[2];
        fw_joint_ref_at(&fw->plan->refs[0], t, &qr[0], &qdr[0]);
        fw_joint_ref_at(&fw->plan->refs[1], t, &qr[1], &qdr[1]);
        fw_pid_step(c->sw_kp, c->sw_ki, c->sw_kv, fw->i_limit, fw->integral, fw->dt, qr, qdr, q,
                    qd, NULL, demand);
        while (fw->next_plateau < fw->plan->n_plateaus &&
               fw->plan->plateaus[fw->next_plateau].t_start <= t + 1e-12) {
            const fw_plateau *p = &fw->plan->plateaus[fw->next_plateau];
            vsrig_event_init(&ev, t, "info", "plateau-start", "velocity plateau");
            vsrig_event_int(&ev, "index", fw->next_plateau);
            vsrig_event_int(&ev, "joint", p->joint);
            vsrig_event_num(&ev, "velocity", p->velocity);
            vsrig_event_num(&ev, "t_start", p->t_start);
            vsrig_event_num(&ev, "t_end", p->t_end);
            vsrig_publish_event(s, &ev);
            fw->next_plateau++;
        }
    } else if (fw->experiment == EX_PRESLIDING) {
        double qr[2], qdr[2], ramp_tau = 0.0;
        fw_joint_ref_at(&fw->ramps->refs[0], t, &qr[0], &qdr[0]);
        fw_joint_ref_at(&fw->ramps->refs[1], t, &qr[1], &qdr[1]);
        int joint = fw_presliding_torque(fw->ramps, t, &ramp_tau);
        int active[2] = {joint != 0, joint != 1};
        fw_pid_step(c->sw_kp, c->sw_ki, c->sw_kv, fw->i_limit, fw->integral, fw->dt, qr, qdr, q,
                    qd, active, demand);
        if (joint != fw->active_ramp && joint >= 0) {
            vsrig_event_init(&ev, t, "info", "ramp-start", "a joint's torque ramps");
            vsrig_event_int(&ev, "joint", joint + 1);
            vsrig_publish_event(s, &ev);
        }
        fw->active_ramp = joint;
        if (joint >= 0) demand[joint] = ramp_tau;
    } else {
        double qr[2], qdr[2];
        const double zero[2] = {0.0, 0.0};
        fw_joint_ref_at(&fw->hold[0], t, &qr[0], &qdr[0]);
        fw_joint_ref_at(&fw->hold[1], t, &qr[1], &qdr[1]);
        fw_pid_step(c->pd_kp, zero, c->pd_kv, zero, fw->integral, fw->dt, qr, qdr, q, qd, NULL,
                    demand);
    }
    if (q[0] < c->q_min[0] || q[0] > c->q_max[0] || q[1] < c->q_min[1] || q[1] > c->q_max[1]) {
        zero_dac(hal);
        vsrig_event_init(&ev, t, "error", "joint-limit", "joint limit reached: torque zeroed, "
                         "trial ended");
        vsrig_event_pair(&ev, "q", q[0], q[1]);
        vsrig_publish_event(s, &ev);
        return VSRIG_JOINT_LIMIT;
    }
    if (fabs(qd[0]) > c->qd_max[0] || fabs(qd[1]) > c->qd_max[1]) {
        zero_dac(hal);
        vsrig_event_init(&ev, t, "error", "joint-limit", "joint speed limit reached (the rig's "
                         "velocity beyond robot.qd_max): torque zeroed, trial ended");
        vsrig_event_pair(&ev, "q", q[0], q[1]);
        vsrig_event_pair(&ev, "qd", qd[0], qd[1]);
        vsrig_event_pair(&ev, "qd_max", c->qd_max[0], c->qd_max[1]);
        vsrig_publish_event(s, &ev);
        return VSRIG_JOINT_LIMIT;
    }
    int32_t codes[2] = {fw_dac_code(c, 0, fw_saturate(demand[0], c->tau_max[0])),
                        fw_dac_code(c, 1, fw_saturate(demand[1], c->tau_max[1]))};
    double tau[2] = {fw_dac_torque(c, 0, codes[0]), fw_dac_torque(c, 1, codes[1])};
    int sat = fabs(demand[0]) > c->tau_max[0] || fabs(demand[1]) > c->tau_max[1];
    if (sat && !fw->saturated) {
        vsrig_event_init(&ev, t, "warning", "saturation", "torque demand beyond the limit");
        vsrig_event_pair(&ev, "tau_demand", demand[0], demand[1]);
        vsrig_event_pair(&ev, "tau_max", c->tau_max[0], c->tau_max[1]);
        vsrig_publish_event(s, &ev);
    }
    fw->saturated = sat;
    vsrig_publish_encoder(s, (uint32_t)k, t, counts, q, qd);
    vsrig_publish_torque(s, (uint32_t)k, t, tau, demand, codes);
    if (fw->experiment == EX_VISUAL_SERVO) vsrig_publish_state(s, (uint32_t)k, t, &st);
    hal->write_dac(hal, codes);
    return VSRIG_RUNNING;
}

void vsrig_firmware_finish(vsrig_firmware *fw, vsrig_hal *hal, vsrig_server *s, int reason) {
    zero_dac(hal);
    double t = fw->last_t;
    if (reason == VSRIG_COMPLETE || reason == VSRIG_JOINT_LIMIT) {
        vsrig_frame f;
        while (hal->leftover_frame != NULL && hal->leftover_frame(hal, &f))
            vsrig_publish_camera(s, f.frame, f.t_capture, f.tick, f.xs, f.valid);
        vsrig_event ev;
        if (reason == VSRIG_COMPLETE) {
            t = (double)fw->ticks * fw->dt;
            vsrig_event_init(&ev, t, "info", "trial-end", "trial complete");
            vsrig_event_int(&ev, "ticks", fw->ticks);
        } else {
            vsrig_event_init(&ev, t, "info", "trial-end", "trial ended by the joint-limit stop");
            vsrig_event_str(&ev, "reason", "joint-limit");
            vsrig_event_pair(&ev, "tau", 0.0, 0.0);
        }
        vsrig_publish_event(s, &ev);
    }
    vsrig_rt_finish(s, reason, t);
}
