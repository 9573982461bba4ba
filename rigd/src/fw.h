/* Internal to the reference firmware and the simulated HAL: the configuration they use and
 * the model kernels (the arithmetic of vsctl/models, vsctl/control, vsctl/velocity, operation
 * for operation, so that `vsctl replay` reproduces this firmware's torques). */
#ifndef VSRIG_FW_H
#define VSRIG_FW_H

#include "vsctl_rig.h"

enum { FLOW_JACOBIAN = 0, FLOW_FRAME_DIFFERENCE, FLOW_CALIBRATED };
enum { LAW_GRADIENT = 0, LAW_NORMALIZED, LAW_SIGMA };

struct vsrig_config {
    char *json;  /* the table as received, re-serialised */
    char rig_id[128];
    double control_hz, camera_hz;
    int cpr;
    int dac_bits;
    double dac_full_scale_v, volts_per_nm[2];
    int vertical;
    double gravity, m[2], l[2], lc[2], inertia[2], tau_max[2], q_min[2], q_max[2], qd_max[2];
    double sigma0[2], sigma1[2], sigma2[2], fc[2], fs[2], vs[2];
    double cam_alpha, cam_theta, cam_beta[2];  /* the plant's camera (simulated HAL only) */
    double task_alpha, task_theta, task_beta[2];  /* [task_camera]: the desired path's */
    int width, height;
    double latency_s, pixel_noise_px;
    int vf_order;
    double vf_cutoff_hz;
    double center[2], radius, omega, pd_init_s, traj_duration_s;
    /* controller */
    int friction, viscous, flow, predict, law;
    double kd[2], alpha[2], gamma_s1[2], gamma_s2[2], kappa_s[2];
    int n_gamma, n_gamma_f, n_gamma_v;
    double gamma[5], gamma_f[4], gamma_v[2];
    double tanh_slope, xi_f, calibration_memory_s, calibration_p0, calibration_min_px;
    double pd_kp[2], pd_kv[2], pd_ramp_fraction, adaptation_nu, adaptation_sigma;
    double est_l[2], est_alpha, est_theta;
    /* sim */
    double q0[2];
    int substeps;
    long long seed;
    double cogging_nm[2], cogging_cycles[2], torque_noise_nm[2];
    /* experiments */
    double move_s, settle_after_move_s, transition_torque_share, integral_limit_share;
    int sw_speeds;
    double sw_v_min_factor, sw_v_max_fraction, sw_min_counts, sw_settle_s, sw_hold_s;
    double sw_pose[2], sw_kp[2], sw_ki[2], sw_kv[2];
    double hold_pose[2], hold_duration_s;
    double ps_peak_fraction, ps_ramp_s, ps_settle_s;
    int ps_cycles;
};

/* models (models.c) */
double fw_round(double x);  /* Python's round(): half to even */
long fw_encoder_counts(double q, int cpr);
double fw_counts_to_angle(long counts, int cpr);
double fw_saturate(double tau, double tau_max);
int fw_dac_code(const vsrig_config *c, int joint, double tau);
double fw_dac_torque(const vsrig_config *c, int joint, int code);
void fw_project(double alpha, double theta, const double beta[2], const double xb[2],
                double out[2]);
void fw_image_velocity(double alpha, double theta, const double xbd[2], double out[2]);
void fw_forward_kinematics(double l1, double l2, const double q[2], double out[2]);
int fw_inverse_kinematics(double l1, double l2, const double x[2], double elbow,
                          double q[2]);
double fw_stribeck(double fc, double fs, double vs, double v);
double fw_lugre(double s0, double s1, double s2, double fc, double fs, double vs, double z,
                double v);
double fw_bristle_step(double s0, double fc, double fs, double vs, double z, double v,
                       double h);
long fw_arrival_tick(double t_capture, double latency_s, double control_hz);
long fw_capture_tick(double t_capture, double control_hz);

/* the rig's velocity estimate (velocity.c) */
#define FW_MAX_ORDER 8
typedef struct {
    int n;  /* order */
    double b[FW_MAX_ORDER + 1], a[FW_MAX_ORDER + 1];
    double fs;
} fw_filter;
typedef struct {
    int started;
    double q_prev[2];
    double z[2][FW_MAX_ORDER];
} fw_filter_state;
int fw_butterworth(int order, double cutoff_hz, double fs, fw_filter *f);
void fw_velocity_step(const fw_filter *f, fw_filter_state *s, const double q[2],
                      double qd[2]);

/* the visual servo (sosm.c) */
typedef struct {
    double xs[2];
    int valid;
    double t_capture;
    double q_capture[2];
} fw_frame_in;

typedef struct {
    int friction, vertical, viscous, law, flow, predict;
    double gravity, dt;
    double kd[2], gamma_s1[2], gamma_s2[2], alpha[2], kappa_s[2];
    int n_theta, n_rigid;
    double gamma[VSRIG_MAX_THETA];
    double nu, leak, tanh_slope, xi_f, cal_forget, cal_p0, cal_min_px;
    double l_hat[2], alpha_hat, theta_hat, cos_hat, sin_hat;
    /* circle */
    double cx, cy, radius, omega, t0;
    double cam_alpha, cam_theta, cam_beta[2];  /* the task camera ([task_camera]) */
    double q_start[2], pd_kp[2], pd_kv[2], pd_ramp_s;
} fw_sosm_params;

typedef struct {
    int have_q_init;
    double q_init[2];
    int servo;
    double ss0[2], int_s[2], int_sign[2];
    double theta[VSRIG_MAX_THETA];
    int have_frame;
    double frame_xs[2], frame_t, frame_p[2], frame_flow[2];
    double cal_m[4], cal_p[3];
} fw_sosm_state;

int fw_sosm_params_from(const vsrig_config *c, fw_sosm_params *p, char *err, size_t errlen);
void fw_sosm_init(const fw_sosm_params *p, fw_sosm_state *s);
/* One tick; tau out, the controller-state record in st. */
void fw_sosm_step(const fw_sosm_params *p, fw_sosm_state *s, double t, const double q[2],
                  const double qd[2], const fw_frame_in *frame, double tau[2],
                  vsrig_state *st);

/* joint-space experiments (experiments.c) */
typedef struct {
    double t0, duration, v0, v1, span;
} fw_segment;
#define FW_MAX_SEGMENTS 160
typedef struct {
    double q_start;
    int n;
    fw_segment seg[FW_MAX_SEGMENTS];
    double starts[FW_MAX_SEGMENTS], q_at[FW_MAX_SEGMENTS];
} fw_joint_ref;
typedef struct {
    int joint;
    double velocity, t_start, t_end;
} fw_plateau;
#define FW_MAX_PLATEAUS 128
typedef struct {
    fw_joint_ref refs[2];
    int n_plateaus;
    fw_plateau plateaus[FW_MAX_PLATEAUS];
    double duration;
} fw_sweep_plan;
int fw_friction_sweep_plan(const vsrig_config *c, const double q0[2], fw_sweep_plan *plan,
                           char *err, size_t errlen);
void fw_joint_ref_at(const fw_joint_ref *r, double t, double *q, double *qd);
/* active: which joints the PID drives (NULL: both); an inactive joint gets zero torque */
void fw_pid_step(const double kp[2], const double ki[2], const double kv[2],
                 const double i_limit[2], double integral[2], double dt,
                 const double q_ref[2], const double qd_ref[2], const double q[2],
                 const double qd[2], const int *active, double tau[2]);
typedef struct {
    int joint;  /* 1-based */
    double t_start, t_end, peak_nm;
} fw_ramp;
typedef struct {
    fw_joint_ref refs[2];
    fw_ramp ramps[2];
    double ramp_s, duration;
} fw_presliding_plan;
int fw_presliding_plan_of(const vsrig_config *c, const double q0[2], fw_presliding_plan *p,
                          char *err, size_t errlen);
/* joint j's move of span rad from t0 in experiments.move_s; -1 (err says why) when its peak
 * speed 2|span|/move_s passes robot.qd_max */
int fw_move(const vsrig_config *c, int j, double t0, double span, fw_segment *out, char *err,
            size_t errlen);
/* (joint index, open-loop torque) when a ramp is active: returns the joint index or -1 */
int fw_presliding_torque(const fw_presliding_plan *p, double t, double *tau);
/* the measured start of the simulated rig: its true start, quantised */
void fw_measured_start(const vsrig_config *c, double q0[2]);

#endif
