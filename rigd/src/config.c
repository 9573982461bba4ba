/* The vsctl configuration table (docs/configuration.md) as the firmware reads it from a
 * `configure` request: every key the firmware and the simulated HAL use, checked for type
 * and for the ranges their arithmetic needs.  (vsctl validates the whole schema before it
 * sends a trial; this is the rig's own check of what it will run.) */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fw.h"
#include "internal.h"

typedef struct {
    char *err;
    size_t errlen;
    int failed;
} ctx;

static void bad(ctx *x, const char *fmt, ...) {
    if (x->failed) return;
    x->failed = 1;
    va_list ap;
    va_start(ap, fmt);
    int n = snprintf(x->err, x->errlen, "rig_config: ");
    if (n > 0 && (size_t)n < x->errlen) vsnprintf(x->err + n, x->errlen - (size_t)n, fmt, ap);
    va_end(ap);
}

static const cJSON *section(ctx *x, const cJSON *root, const char *name) {
    const cJSON *s = cJSON_GetObjectItemCaseSensitive(root, name);
    if (!cJSON_IsObject(s)) {
        bad(x, "[%s]: missing or not a table", name);
        return NULL;
    }
    return s;
}

static const cJSON *item(ctx *x, const cJSON *sec, const char *sname, const char *key) {
    if (sec == NULL) return NULL;
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(sec, key);
    if (v == NULL) bad(x, "%s.%s: missing", sname, key);
    return v;
}

/* The readers below take what the contract (vsrig_trial_check: every key's type, list
 * length and physical range, from vsctl's field table) has already checked; what they check
 * themselves is only what this code needs not to misread: a number is a number, a list fits
 * its array. */
static double num(ctx *x, const cJSON *sec, const char *sname, const char *key) {
    const cJSON *v = item(x, sec, sname, key);
    if (v == NULL) return 0.0;
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble)) {
        bad(x, "%s.%s: expected a number", sname, key);
        return 0.0;
    }
    return v->valuedouble;
}

static int integer(ctx *x, const cJSON *sec, const char *sname, const char *key) {
    double d = num(x, sec, sname, key);
    if (!x->failed && (d != floor(d) || fabs(d) > 2147483647.0))
        bad(x, "%s.%s = %g: expected an integer", sname, key, d);
    return x->failed ? 0 : (int)d;
}

/* a list of 1..capacity numbers; returns the count */
static int list(ctx *x, const cJSON *sec, const char *sname, const char *key, double *out,
                int capacity) {
    const cJSON *v = item(x, sec, sname, key);
    if (v == NULL) return 0;
    if (cJSON_IsNumber(v) && isfinite(v->valuedouble)) {  /* one value for the whole list */
        out[0] = v->valuedouble;
        return 1;
    }
    int n = cJSON_IsArray(v) ? cJSON_GetArraySize(v) : -1;
    if (n < 1 || n > capacity) {
        bad(x, "%s.%s: expected a list of 1 to %d numbers", sname, key, capacity);
        return 0;
    }
    int i = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, v) {
        if (!cJSON_IsNumber(e) || !isfinite(e->valuedouble)) {
            bad(x, "%s.%s: expected numbers", sname, key);
            return 0;
        }
        out[i++] = e->valuedouble;
    }
    return n;
}

static void pair(ctx *x, const cJSON *sec, const char *sname, const char *key, double out[2]) {
    const cJSON *v = item(x, sec, sname, key);
    if (v != NULL && !(cJSON_IsArray(v) && cJSON_GetArraySize(v) == 2)) {
        bad(x, "%s.%s: expected a list of 2 numbers", sname, key);
        return;
    }
    list(x, sec, sname, key, out, 2);
}

static int choice(ctx *x, const cJSON *sec, const char *sname, const char *key,
                  const char *const *names, int n) {
    const cJSON *v = item(x, sec, sname, key);
    if (v == NULL) return 0;
    if (cJSON_IsString(v))
        for (int i = 0; i < n; i++)
            if (strcmp(v->valuestring, names[i]) == 0) return i;
    char opts[256] = "";
    for (int i = 0; i < n; i++) {
        strncat(opts, names[i], sizeof opts - strlen(opts) - 1);
        if (i + 1 < n) strncat(opts, ", ", sizeof opts - strlen(opts) - 1);
    }
    bad(x, "%s.%s: expected one of %s", sname, key, opts);
    return 0;
}

static int boolean(ctx *x, const cJSON *sec, const char *sname, const char *key) {
    const cJSON *v = item(x, sec, sname, key);
    if (v == NULL) return 0;
    if (!cJSON_IsBool(v)) bad(x, "%s.%s: expected true or false", sname, key);
    return cJSON_IsTrue(v);
}

static vsrig_config *parse_table(cJSON *root, char *err, size_t errlen);

vsrig_config *vsrig_config_parse(const char *json, char *err, size_t errlen) {
    cJSON *root = cJSON_Parse(json);
    cJSON *trial = cJSON_CreateObject();  /* the table as a trial's, for the contract */
    vsrig_config *c = NULL;
    if (trial != NULL && cJSON_AddItemReferenceToObject(trial, "rig_config", root) &&
        vsrig_trial_check(trial, err, errlen) == 0)
        c = parse_table(root, err, errlen);
    else if (trial == NULL)
        snprintf(err, errlen, "out of memory");
    cJSON_Delete(trial);  /* a reference: root stays */
    cJSON_Delete(root);
    return c;
}

vsrig_config *vsrig_config_from_trial(const char *trial_json, char *err, size_t errlen) {
    cJSON *trial = cJSON_Parse(trial_json);
    vsrig_config *c = NULL;
    if (trial == NULL)
        snprintf(err, errlen, "trial: not JSON");
    else if (vsrig_trial_check(trial, err, errlen) == 0)
        c = parse_table(cJSON_GetObjectItemCaseSensitive(trial, "rig_config"), err, errlen);
    cJSON_Delete(trial);
    return c;
}

/* root: the table (kept by the caller; its numbers become raw items as it is echoed) */
static vsrig_config *parse_table(cJSON *root, char *err, size_t errlen) {
    ctx x = {err, errlen, 0};
    if (!cJSON_IsObject(root)) {
        snprintf(err, errlen, "rig_config: expected a table (JSON object)");
        return NULL;
    }
    vsrig_config *c = calloc(1, sizeof *c);
    if (c == NULL) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    const cJSON *s;
    s = section(&x, root, "rig");
    const cJSON *id = item(&x, s, "rig", "id");
    if (id != NULL && !cJSON_IsString(id)) bad(&x, "rig.id: expected a string");
    snprintf(c->rig_id, sizeof c->rig_id, "%s", cJSON_IsString(id) ? id->valuestring : "rig");
    s = section(&x, root, "rates");
    c->control_hz = num(&x, s, "rates", "control_hz");
    c->camera_hz = num(&x, s, "rates", "camera_hz");
    if (!x.failed && c->camera_hz > c->control_hz) bad(&x, "rates.camera_hz above control_hz");
    s = section(&x, root, "encoder");
    c->cpr = integer(&x, s, "encoder", "cpr");
    s = section(&x, root, "dac");
    c->dac_bits = integer(&x, s, "dac", "bits");
    c->dac_full_scale_v = num(&x, s, "dac", "full_scale_v");
    pair(&x, s, "dac", "volts_per_nm", c->volts_per_nm);
    s = section(&x, root, "robot");
    static const char *const planes[] = {"horizontal", "vertical"};
    c->vertical = choice(&x, s, "robot", "plane", planes, 2);
    c->gravity = num(&x, s, "robot", "gravity");
    pair(&x, s, "robot", "m", c->m);
    pair(&x, s, "robot", "l", c->l);
    pair(&x, s, "robot", "lc", c->lc);
    pair(&x, s, "robot", "inertia", c->inertia);
    pair(&x, s, "robot", "tau_max", c->tau_max);
    pair(&x, s, "robot", "q_min", c->q_min);
    pair(&x, s, "robot", "q_max", c->q_max);
    pair(&x, s, "robot", "qd_max", c->qd_max);
    s = section(&x, root, "friction");
    pair(&x, s, "friction", "sigma0", c->sigma0);
    pair(&x, s, "friction", "sigma1", c->sigma1);
    pair(&x, s, "friction", "sigma2", c->sigma2);
    pair(&x, s, "friction", "fc", c->fc);
    pair(&x, s, "friction", "fs", c->fs);
    pair(&x, s, "friction", "vs", c->vs);
    s = section(&x, root, "camera");
    c->cam_alpha = num(&x, s, "camera", "alpha");
    c->cam_theta = num(&x, s, "camera", "theta");
    pair(&x, s, "camera", "beta", c->cam_beta);
    c->width = integer(&x, s, "camera", "width");
    c->height = integer(&x, s, "camera", "height");
    c->latency_s = num(&x, s, "camera", "latency_s");
    c->pixel_noise_px = num(&x, s, "camera", "pixel_noise_px");
    /* the firmware's camera model of the task: the desired image path is mapped through it,
       never through the plant's [camera] (which only the simulated HAL reads) */
    s = section(&x, root, "task_camera");
    c->task_alpha = num(&x, s, "task_camera", "alpha");
    c->task_theta = num(&x, s, "task_camera", "theta");
    pair(&x, s, "task_camera", "beta", c->task_beta);
    s = section(&x, root, "velocity_filter");
    c->vf_order = integer(&x, s, "velocity_filter", "order");
    c->vf_cutoff_hz = num(&x, s, "velocity_filter", "cutoff_hz");
    if (!x.failed && c->vf_cutoff_hz >= c->control_hz / 2)
        bad(&x, "velocity_filter.cutoff_hz: expected below control_hz / 2");
    s = section(&x, root, "trajectory");
    static const char *const kinds[] = {"circle"};
    choice(&x, s, "trajectory", "kind", kinds, 1);
    pair(&x, s, "trajectory", "center", c->center);
    c->radius = num(&x, s, "trajectory", "radius");
    c->omega = num(&x, s, "trajectory", "omega");
    c->pd_init_s = num(&x, s, "trajectory", "pd_init_s");
    c->traj_duration_s = num(&x, s, "trajectory", "duration_s");
    s = section(&x, root, "controller");
    static const char *const ckinds[] = {"sosm", "sosm-friction"};
    c->friction = choice(&x, s, "controller", "kind", ckinds, 2);
    pair(&x, s, "controller", "kd", c->kd);
    pair(&x, s, "controller", "gamma_s1", c->gamma_s1);
    pair(&x, s, "controller", "gamma_s2", c->gamma_s2);
    pair(&x, s, "controller", "alpha", c->alpha);
    pair(&x, s, "controller", "kappa_s", c->kappa_s);
    int nr = c->vertical ? 5 : 3;
    c->n_gamma = list(&x, s, "controller", "gamma", c->gamma, 5);
    if (!x.failed && c->n_gamma != 1 && c->n_gamma != nr)
        bad(&x, "controller.gamma: expected 1 or %d values", nr);
    c->n_gamma_f = list(&x, s, "controller", "gamma_f", c->gamma_f, 4);
    if (!x.failed && c->n_gamma_f != 1 && c->n_gamma_f != 4)
        bad(&x, "controller.gamma_f: expected 1 or 4 values");
    c->n_gamma_v = list(&x, s, "controller", "gamma_v", c->gamma_v, 2);
    c->tanh_slope = num(&x, s, "controller", "tanh_slope");
    c->xi_f = num(&x, s, "controller", "xi_f");
    static const char *const flows[] = {"jacobian", "frame-difference", "calibrated"};
    c->flow = choice(&x, s, "controller", "visual_flow", flows, 3);
    c->calibration_memory_s = num(&x, s, "controller", "calibration_memory_s");
    static const char *const positions[] = {"hold", "predict"};
    c->predict = choice(&x, s, "controller", "image_position", positions, 2);
    c->viscous = boolean(&x, s, "controller", "viscous_regressor");
    static const char *const laws[] = {"gradient", "normalized", "sigma-modification"};
    c->law = choice(&x, s, "controller", "adaptation_law", laws, 3);
    c->adaptation_nu = num(&x, s, "controller", "adaptation_nu");
    c->adaptation_sigma = num(&x, s, "controller", "adaptation_sigma");
    c->calibration_p0 = num(&x, s, "controller", "calibration_p0");
    c->calibration_min_px = num(&x, s, "controller", "calibration_min_px");
    pair(&x, s, "controller", "pd_kp", c->pd_kp);
    pair(&x, s, "controller", "pd_kv", c->pd_kv);
    c->pd_ramp_fraction = num(&x, s, "controller", "pd_ramp_fraction");
    s = section(&x, root, "estimates");
    pair(&x, s, "estimates", "l", c->est_l);
    c->est_alpha = num(&x, s, "estimates", "alpha");
    c->est_theta = num(&x, s, "estimates", "theta");
    s = section(&x, root, "sim");
    pair(&x, s, "sim", "q0", c->q0);
    c->substeps = integer(&x, s, "sim", "plant_substeps");
    c->seed = (long long)num(&x, s, "sim", "seed");
    pair(&x, s, "sim", "cogging_nm", c->cogging_nm);
    pair(&x, s, "sim", "cogging_cycles", c->cogging_cycles);
    pair(&x, s, "sim", "torque_noise_nm", c->torque_noise_nm);
    s = section(&x, root, "experiments");
    c->move_s = num(&x, s, "experiments", "move_s");
    c->settle_after_move_s = num(&x, s, "experiments", "settle_after_move_s");
    c->transition_torque_share = num(&x, s, "experiments", "transition_torque_share");
    c->integral_limit_share = num(&x, s, "experiments", "integral_limit_share");
    const cJSON *sw = s ? cJSON_GetObjectItemCaseSensitive(s, "friction_sweep") : NULL;
    if (s && !cJSON_IsObject(sw)) bad(&x, "[experiments.friction_sweep]: missing");
    const char *swn = "experiments.friction_sweep";
    c->sw_speeds = integer(&x, sw, swn, "speeds");
    c->sw_v_min_factor = num(&x, sw, swn, "v_min_factor");
    c->sw_v_max_fraction = num(&x, sw, swn, "v_max_fraction");
    c->sw_min_counts = num(&x, sw, swn, "min_counts");
    c->sw_settle_s = num(&x, sw, swn, "settle_s");
    c->sw_hold_s = num(&x, sw, swn, "hold_s");
    pair(&x, sw, swn, "pose", c->sw_pose);
    pair(&x, sw, swn, "kp", c->sw_kp);
    pair(&x, sw, swn, "ki", c->sw_ki);
    pair(&x, sw, swn, "kv", c->sw_kv);
    const cJSON *ph = s ? cJSON_GetObjectItemCaseSensitive(s, "pd_hold") : NULL;
    if (s && !cJSON_IsObject(ph)) bad(&x, "[experiments.pd_hold]: missing");
    pair(&x, ph, "experiments.pd_hold", "pose", c->hold_pose);
    c->hold_duration_s = num(&x, ph, "experiments.pd_hold", "duration_s");
    const cJSON *ps = s ? cJSON_GetObjectItemCaseSensitive(s, "presliding") : NULL;
    if (s && !cJSON_IsObject(ps)) bad(&x, "[experiments.presliding]: missing");
    const char *psn = "experiments.presliding";
    c->ps_peak_fraction = num(&x, ps, psn, "peak_fraction");
    c->ps_ramp_s = num(&x, ps, psn, "ramp_s");
    c->ps_cycles = integer(&x, ps, psn, "cycles");
    c->ps_settle_s = num(&x, ps, psn, "settle_s");
    if (!x.failed && c->vf_order > FW_MAX_ORDER)
        bad(&x, "velocity_filter.order %d: this firmware's filter holds at most %d", c->vf_order,
            FW_MAX_ORDER);
    /* the rules between keys, as vsctl/config/schema.py states them (docs/rig-protocol.md) */
    for (int j = 0; !x.failed && j < 2; j++) {
        if (c->fs[j] < c->fc[j]) bad(&x, "friction.fs[%d] = %g: expected at least friction.fc",
                                     j, c->fs[j]);
        else if (c->q_min[j] >= c->q_max[j])
            bad(&x, "robot.q_min[%d] = %g: expected below robot.q_max", j, c->q_min[j]);
        else if (c->q0[j] < c->q_min[j] || c->q0[j] > c->q_max[j])
            bad(&x, "sim.q0[%d] = %g: expected within the joint limits [%g, %g]", j, c->q0[j],
                c->q_min[j], c->q_max[j]);
        else if (c->lc[j] > c->l[j])
            bad(&x, "robot.lc[%d] = %g: expected at most the link length robot.l", j,
                c->lc[j]);
    }
    for (int j = 0; !x.failed && j < 2; j++) {
        if (c->sw_pose[j] < c->q_min[j] || c->sw_pose[j] > c->q_max[j])
            bad(&x, "experiments.friction_sweep.pose[%d] = %g: expected within the joint "
                "limits", j, c->sw_pose[j]);
        else if (c->hold_pose[j] < c->q_min[j] || c->hold_pose[j] > c->q_max[j])
            bad(&x, "experiments.pd_hold.pose[%d] = %g: expected within the joint limits", j,
                c->hold_pose[j]);
    }
    if (!x.failed && !(c->pd_init_s < c->traj_duration_s))
        bad(&x, "trajectory.pd_init_s = %g: expected shorter than trajectory.duration_s",
            c->pd_init_s);
    if (!x.failed && c->n_gamma_v != 1 && c->n_gamma_v != 2)
        bad(&x, "controller.gamma_v: expected 1 or 2 values");
    if (!x.failed) {
        double reach = c->l[0] + c->l[1];
        double far = sqrt(c->center[0] * c->center[0] + c->center[1] * c->center[1]);
        if (!(far + c->radius < reach))
            bad(&x, "trajectory.radius = %g: expected a circle inside the arm's reach of %g m",
                c->radius, reach);
    }
    if (x.failed) {
        free(c);
        return NULL;
    }
    vsrig_json_exact(root);
    c->json = cJSON_PrintUnformatted(root);
    return c;
}

void vsrig_config_free(vsrig_config *c) {
    if (c == NULL) return;
    free(c->json);
    free(c);
}

char *vsrig_truth_json(const vsrig_config *c) {
    cJSON *o = cJSON_CreateObject();
    cJSON *r = cJSON_AddObjectToObject(o, "robot");
    cJSON_AddItemToObject(r, "m", cJSON_CreateDoubleArray(c->m, 2));
    cJSON_AddItemToObject(r, "l", cJSON_CreateDoubleArray(c->l, 2));
    cJSON_AddItemToObject(r, "lc", cJSON_CreateDoubleArray(c->lc, 2));
    cJSON_AddItemToObject(r, "inertia", cJSON_CreateDoubleArray(c->inertia, 2));
    cJSON_AddStringToObject(r, "plane", c->vertical ? "vertical" : "horizontal");
    cJSON *cam = cJSON_AddObjectToObject(o, "camera");
    cJSON_AddNumberToObject(cam, "alpha", c->cam_alpha);
    cJSON_AddNumberToObject(cam, "theta", c->cam_theta);
    cJSON_AddItemToObject(cam, "beta", cJSON_CreateDoubleArray(c->cam_beta, 2));
    cJSON_AddNumberToObject(cam, "latency_s", c->latency_s);
    cJSON *fr = cJSON_AddArrayToObject(o, "friction");
    for (int j = 0; j < 2; j++) {
        cJSON *f = cJSON_CreateObject();
        cJSON_AddNumberToObject(f, "joint", j + 1);
        cJSON_AddNumberToObject(f, "sigma0", c->sigma0[j]);
        cJSON_AddNumberToObject(f, "sigma1", c->sigma1[j]);
        cJSON_AddNumberToObject(f, "sigma2", c->sigma2[j]);
        cJSON_AddNumberToObject(f, "fc", c->fc[j]);
        cJSON_AddNumberToObject(f, "fs", c->fs[j]);
        cJSON_AddNumberToObject(f, "vs", c->vs[j]);
        cJSON_AddItemToArray(fr, f);
    }
    vsrig_json_exact(o);
    char *text = cJSON_PrintUnformatted(o);
    cJSON_Delete(o);
    return text;
}
