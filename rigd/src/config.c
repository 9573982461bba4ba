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

/* lo/hi inclusive bounds; open_lo: the lower bound excluded */
static double num(ctx *x, const cJSON *sec, const char *sname, const char *key, double lo,
                  double hi, int open_lo) {
    const cJSON *v = item(x, sec, sname, key);
    if (v == NULL) return 0.0;
    if (!cJSON_IsNumber(v) || !isfinite(v->valuedouble)) {
        bad(x, "%s.%s: expected a number", sname, key);
        return 0.0;
    }
    double d = v->valuedouble;
    if (d < lo || d > hi || (open_lo && d == lo)) {
        bad(x, "%s.%s = %g: expected %s%g to %g", sname, key, d, open_lo ? "more than " : "",
            lo, hi);
    }
    return d;
}

static int integer(ctx *x, const cJSON *sec, const char *sname, const char *key, int lo,
                   int hi) {
    double d = num(x, sec, sname, key, lo, hi, 0);
    if (!x->failed && d != floor(d)) bad(x, "%s.%s = %g: expected an integer", sname, key, d);
    return (int)d;
}

/* a list of 1..max numbers; returns the count */
static int list(ctx *x, const cJSON *sec, const char *sname, const char *key, double *out,
                int min_n, int max_n, double lo, double hi, int open_lo) {
    const cJSON *v = item(x, sec, sname, key);
    if (v == NULL) return 0;
    int n = cJSON_IsArray(v) ? cJSON_GetArraySize(v) : -1;
    if (n < min_n || n > max_n) {
        if (min_n == max_n)
            bad(x, "%s.%s: expected a list of %d numbers", sname, key, min_n);
        else
            bad(x, "%s.%s: expected a list of %d to %d numbers", sname, key, min_n, max_n);
        return 0;
    }
    int i = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, v) {
        if (!cJSON_IsNumber(e) || !isfinite(e->valuedouble)) {
            bad(x, "%s.%s: expected numbers", sname, key);
            return 0;
        }
        double d = e->valuedouble;
        if (d < lo || d > hi || (open_lo && d == lo)) {
            bad(x, "%s.%s[%d] = %g: expected %s%g to %g", sname, key, i, d,
                open_lo ? "more than " : "", lo, hi);
            return 0;
        }
        out[i++] = d;
    }
    return n;
}

static void pair(ctx *x, const cJSON *sec, const char *sname, const char *key, double out[2],
                 double lo, double hi, int open_lo) {
    list(x, sec, sname, key, out, 2, 2, lo, hi, open_lo);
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

#define BIG 1e12

static vsrig_config *parse_table(cJSON *root, char *err, size_t errlen);

vsrig_config *vsrig_config_parse(const char *json, char *err, size_t errlen) {
    cJSON *root = cJSON_Parse(json);
    vsrig_config *c = parse_table(root, err, errlen);
    cJSON_Delete(root);
    return c;
}

vsrig_config *vsrig_config_from_trial(const char *trial_json, char *err, size_t errlen) {
    cJSON *trial = cJSON_Parse(trial_json);
    cJSON *table = cJSON_IsObject(trial) ? cJSON_GetObjectItemCaseSensitive(trial, "rig_config")
                                         : NULL;
    vsrig_config *c = parse_table(table, err, errlen);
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
    c->control_hz = num(&x, s, "rates", "control_hz", 0, 1e5, 1);
    c->camera_hz = num(&x, s, "rates", "camera_hz", 0, 1e4, 1);
    if (!x.failed && c->camera_hz > c->control_hz) bad(&x, "rates.camera_hz above control_hz");
    s = section(&x, root, "encoder");
    c->cpr = integer(&x, s, "encoder", "cpr", 1, 1 << 30);
    s = section(&x, root, "dac");
    c->dac_bits = integer(&x, s, "dac", "bits", 2, 24);
    c->dac_full_scale_v = num(&x, s, "dac", "full_scale_v", 0, 1e3, 1);
    pair(&x, s, "dac", "volts_per_nm", c->volts_per_nm, 0, BIG, 1);
    s = section(&x, root, "robot");
    static const char *const planes[] = {"horizontal", "vertical"};
    c->vertical = choice(&x, s, "robot", "plane", planes, 2);
    c->gravity = num(&x, s, "robot", "gravity", 0, 100, 0);
    pair(&x, s, "robot", "m", c->m, 0, BIG, 1);
    pair(&x, s, "robot", "l", c->l, 0, BIG, 1);
    pair(&x, s, "robot", "lc", c->lc, 0, BIG, 0);
    pair(&x, s, "robot", "inertia", c->inertia, 0, BIG, 0);
    pair(&x, s, "robot", "tau_max", c->tau_max, 0, BIG, 1);
    pair(&x, s, "robot", "q_min", c->q_min, -BIG, BIG, 0);
    pair(&x, s, "robot", "q_max", c->q_max, -BIG, BIG, 0);
    pair(&x, s, "robot", "qd_max", c->qd_max, 0, BIG, 1);
    s = section(&x, root, "friction");
    pair(&x, s, "friction", "sigma0", c->sigma0, 0, BIG, 1);
    pair(&x, s, "friction", "sigma1", c->sigma1, 0, BIG, 0);
    pair(&x, s, "friction", "sigma2", c->sigma2, 0, BIG, 0);
    pair(&x, s, "friction", "fc", c->fc, 0, BIG, 1);
    pair(&x, s, "friction", "fs", c->fs, 0, BIG, 1);
    pair(&x, s, "friction", "vs", c->vs, 0, BIG, 1);
    s = section(&x, root, "camera");
    c->cam_alpha = num(&x, s, "camera", "alpha", 0, BIG, 1);
    c->cam_theta = num(&x, s, "camera", "theta", -10, 10, 0);
    pair(&x, s, "camera", "beta", c->cam_beta, -BIG, BIG, 0);
    c->width = integer(&x, s, "camera", "width", 1, 1 << 20);
    c->height = integer(&x, s, "camera", "height", 1, 1 << 20);
    c->latency_s = num(&x, s, "camera", "latency_s", 0, 10, 0);
    c->pixel_noise_px = num(&x, s, "camera", "pixel_noise_px", 0, 1e3, 0);
    /* the firmware's camera model of the task; a table written before [task_camera] existed
       mapped its task through its one [camera] (docs/log-format.md) */
    if (cJSON_GetObjectItemCaseSensitive(root, "task_camera") != NULL) {
        s = section(&x, root, "task_camera");
        c->task_alpha = num(&x, s, "task_camera", "alpha", 0, BIG, 1);
        c->task_theta = num(&x, s, "task_camera", "theta", -10, 10, 0);
        pair(&x, s, "task_camera", "beta", c->task_beta, -BIG, BIG, 0);
    } else {
        c->task_alpha = c->cam_alpha, c->task_theta = c->cam_theta;
        c->task_beta[0] = c->cam_beta[0], c->task_beta[1] = c->cam_beta[1];
    }
    s = section(&x, root, "velocity_filter");
    c->vf_order = integer(&x, s, "velocity_filter", "order", 1, FW_MAX_ORDER);
    c->vf_cutoff_hz = num(&x, s, "velocity_filter", "cutoff_hz", 0, 1e5, 1);
    if (!x.failed && c->vf_cutoff_hz >= c->control_hz / 2)
        bad(&x, "velocity_filter.cutoff_hz: expected below control_hz / 2");
    s = section(&x, root, "trajectory");
    static const char *const kinds[] = {"circle"};
    choice(&x, s, "trajectory", "kind", kinds, 1);
    pair(&x, s, "trajectory", "center", c->center, -BIG, BIG, 0);
    c->radius = num(&x, s, "trajectory", "radius", 0, BIG, 0);
    c->omega = num(&x, s, "trajectory", "omega", -1e3, 1e3, 0);
    c->pd_init_s = num(&x, s, "trajectory", "pd_init_s", 0, 1e5, 0);
    c->traj_duration_s = num(&x, s, "trajectory", "duration_s", 0, 86400, 1);
    s = section(&x, root, "controller");
    static const char *const ckinds[] = {"sosm", "sosm-friction"};
    c->friction = choice(&x, s, "controller", "kind", ckinds, 2);
    pair(&x, s, "controller", "kd", c->kd, 0, 1e4, 1);
    pair(&x, s, "controller", "gamma_s1", c->gamma_s1, 0, 1e4, 0);
    pair(&x, s, "controller", "gamma_s2", c->gamma_s2, 0, 1e6, 0);
    pair(&x, s, "controller", "alpha", c->alpha, 0, 1e4, 1);
    pair(&x, s, "controller", "kappa_s", c->kappa_s, 0, 1e4, 0);
    int nr = c->vertical ? 5 : 3;
    c->n_gamma = list(&x, s, "controller", "gamma", c->gamma, 1, 5, 0, BIG, 0);
    if (!x.failed && c->n_gamma != 1 && c->n_gamma != nr)
        bad(&x, "controller.gamma: expected 1 or %d values", nr);
    c->n_gamma_f = list(&x, s, "controller", "gamma_f", c->gamma_f, 1, 4, 0, BIG, 0);
    if (!x.failed && c->n_gamma_f != 1 && c->n_gamma_f != 4)
        bad(&x, "controller.gamma_f: expected 1 or 4 values");
    c->n_gamma_v = list(&x, s, "controller", "gamma_v", c->gamma_v, 1, 2, 0, BIG, 0);
    c->tanh_slope = num(&x, s, "controller", "tanh_slope", 0, 1e6, 1);
    c->xi_f = num(&x, s, "controller", "xi_f", 0, 1e6, 1);
    static const char *const flows[] = {"jacobian", "frame-difference", "calibrated"};
    c->flow = choice(&x, s, "controller", "visual_flow", flows, 3);
    c->calibration_memory_s = num(&x, s, "controller", "calibration_memory_s", 0, 1e6, 1);
    static const char *const positions[] = {"hold", "predict"};
    c->predict = choice(&x, s, "controller", "image_position", positions, 2);
    c->viscous = boolean(&x, s, "controller", "viscous_regressor");
    static const char *const laws[] = {"gradient", "normalized", "sigma-modification"};
    c->law = choice(&x, s, "controller", "adaptation_law", laws, 3);
    c->adaptation_nu = num(&x, s, "controller", "adaptation_nu", 0, 1e6, 0);
    c->adaptation_sigma = num(&x, s, "controller", "adaptation_sigma", 0, 1e6, 0);
    c->calibration_p0 = num(&x, s, "controller", "calibration_p0", 0, 1e6, 1);
    c->calibration_min_px = num(&x, s, "controller", "calibration_min_px", 0, 1e6, 0);
    pair(&x, s, "controller", "pd_kp", c->pd_kp, 0, 1e6, 0);
    pair(&x, s, "controller", "pd_kv", c->pd_kv, 0, 1e6, 0);
    c->pd_ramp_fraction = num(&x, s, "controller", "pd_ramp_fraction", 0, 1, 0);
    s = section(&x, root, "estimates");
    pair(&x, s, "estimates", "l", c->est_l, 0, BIG, 1);
    c->est_alpha = num(&x, s, "estimates", "alpha", 0, BIG, 1);
    c->est_theta = num(&x, s, "estimates", "theta", -10, 10, 0);
    s = section(&x, root, "sim");
    pair(&x, s, "sim", "q0", c->q0, -BIG, BIG, 0);
    c->substeps = integer(&x, s, "sim", "plant_substeps", 1, 10000);
    c->seed = (long long)num(&x, s, "sim", "seed", 0, 9007199254740992.0, 0);
    pair(&x, s, "sim", "cogging_nm", c->cogging_nm, 0, BIG, 0);
    pair(&x, s, "sim", "cogging_cycles", c->cogging_cycles, 0, 1e6, 0);
    pair(&x, s, "sim", "torque_noise_nm", c->torque_noise_nm, 0, BIG, 0);
    s = section(&x, root, "experiments");
    c->move_s = num(&x, s, "experiments", "move_s", 0, 1e5, 1);
    c->settle_after_move_s = num(&x, s, "experiments", "settle_after_move_s", 0, 1e5, 0);
    c->transition_torque_share = num(&x, s, "experiments", "transition_torque_share", 0, 1, 1);
    c->integral_limit_share = num(&x, s, "experiments", "integral_limit_share", 0, 1, 0);
    const cJSON *sw = s ? cJSON_GetObjectItemCaseSensitive(s, "friction_sweep") : NULL;
    if (s && !cJSON_IsObject(sw)) bad(&x, "[experiments.friction_sweep]: missing");
    const char *swn = "experiments.friction_sweep";
    c->sw_speeds = integer(&x, sw, swn, "speeds", 2, 50);
    c->sw_v_min_factor = num(&x, sw, swn, "v_min_factor", 0, 1e6, 1);
    c->sw_v_max_fraction = num(&x, sw, swn, "v_max_fraction", 0, 1, 1);
    c->sw_min_counts = num(&x, sw, swn, "min_counts", 0, 1e9, 0);
    c->sw_settle_s = num(&x, sw, swn, "settle_s", 0, 1e5, 0);
    c->sw_hold_s = num(&x, sw, swn, "hold_s", 0, 1e5, 0);
    pair(&x, sw, swn, "pose", c->sw_pose, -BIG, BIG, 0);
    pair(&x, sw, swn, "kp", c->sw_kp, 0, 1e6, 0);
    pair(&x, sw, swn, "ki", c->sw_ki, 0, 1e6, 0);
    pair(&x, sw, swn, "kv", c->sw_kv, 0, 1e6, 0);
    const cJSON *ph = s ? cJSON_GetObjectItemCaseSensitive(s, "pd_hold") : NULL;
    if (s && !cJSON_IsObject(ph)) bad(&x, "[experiments.pd_hold]: missing");
    pair(&x, ph, "experiments.pd_hold", "pose", c->hold_pose, -BIG, BIG, 0);
    c->hold_duration_s = num(&x, ph, "experiments.pd_hold", "duration_s", 0, 86400, 1);
    const cJSON *ps = s ? cJSON_GetObjectItemCaseSensitive(s, "presliding") : NULL;
    if (s && !cJSON_IsObject(ps)) bad(&x, "[experiments.presliding]: missing");
    const char *psn = "experiments.presliding";
    c->ps_peak_fraction = num(&x, ps, psn, "peak_fraction", 0, 10, 1);
    c->ps_ramp_s = num(&x, ps, psn, "ramp_s", 0, 1e5, 1);
    c->ps_cycles = integer(&x, ps, psn, "cycles", 1, 1000);
    c->ps_settle_s = num(&x, ps, psn, "settle_s", 0, 1e5, 0);
    for (int j = 0; !x.failed && j < 2; j++) {
        if (c->q_min[j] >= c->q_max[j]) bad(&x, "robot.q_min[%d] not below q_max", j);
        if (c->fs[j] < c->fc[j]) bad(&x, "friction.fs[%d] below fc", j);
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
