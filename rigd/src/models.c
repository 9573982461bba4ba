/* Model kernels of the rig: encoder, DAC, camera, kinematics, LuGre friction — the arithmetic
 * of vsctl/models/{sensors,camera,arm,lugre}.py operation for operation (paper eqs. 7, 9, 10,
 * 35), so both implementations compute the same doubles from the same inputs. */
#include <math.h>

#include "fw.h"

#define FW_PI 3.141592653589793

double fw_round(double x) { return nearbyint(x); }  /* half to even, as Python's round */

long fw_encoder_counts(double q, int cpr) {
    return (long)floor(q * (double)cpr / (2.0 * FW_PI));
}

double fw_counts_to_angle(long counts, int cpr) {
    return (double)counts * (2.0 * FW_PI / (double)cpr);
}

double fw_saturate(double tau, double tau_max) {
    double lo = -tau_max;
    double m = tau_max < tau ? tau_max : tau;
    return lo > m ? lo : m;
}

static double dac_lsb(const vsrig_config *c) {
    return 2.0 * c->dac_full_scale_v / pow(2.0, c->dac_bits);
}

int fw_dac_code(const vsrig_config *c, int joint, double tau) {
    double code = fw_round(tau * c->volts_per_nm[joint] / dac_lsb(c));
    double lo = -pow(2.0, c->dac_bits - 1), hi = pow(2.0, c->dac_bits - 1) - 1;
    if (code < lo) code = lo;
    if (code > hi) code = hi;
    return (int)code;
}

double fw_dac_torque(const vsrig_config *c, int joint, int code) {
    return (double)code * dac_lsb(c) / c->volts_per_nm[joint];
}

void fw_project(double alpha, double theta, const double beta[2], const double xb[2],
                double out[2]) {
    double c = cos(theta), s = sin(theta);
    double u = c * xb[0] - s * xb[1], v = s * xb[0] + c * xb[1];
    out[0] = alpha * u + beta[0];
    out[1] = alpha * v + beta[1];
}

void fw_image_velocity(double alpha, double theta, const double xbd[2], double out[2]) {
    double c = cos(theta), s = sin(theta);
    double u = c * xbd[0] - s * xbd[1], v = s * xbd[0] + c * xbd[1];
    out[0] = alpha * u;
    out[1] = alpha * v;
}

void fw_forward_kinematics(double l1, double l2, const double q[2], double out[2]) {
    double q12 = q[0] + q[1];
    out[0] = l1 * cos(q[0]) + l2 * cos(q12);
    out[1] = l1 * sin(q[0]) + l2 * sin(q12);
}

int fw_inverse_kinematics(double l1, double l2, const double x[2], double elbow, double q[2]) {
    double r2 = x[0] * x[0] + x[1] * x[1];
    double c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if (!(c2 >= -1.0 && c2 <= 1.0)) return -1;
    double q2 = copysign(acos(c2), elbow);
    q[0] = atan2(x[1], x[0]) - atan2(l2 * sin(q2), l1 + l2 * cos(q2));
    q[1] = q2;
    return 0;
}

double fw_stribeck(double fc, double fs, double vs, double v) {
    double r = v / vs;
    return fc + (fs - fc) * exp(-r * r);
}

double fw_lugre(double s0, double s1, double s2, double fc, double fs, double vs, double z,
                double v) {
    double zr = v - s0 * fabs(v) * z / fw_stribeck(fc, fs, vs, v);
    return s0 * z + s1 * zr + s2 * v;
}

double fw_bristle_step(double s0, double fc, double fs, double vs, double z, double v,
                       double h) {
    if (v == 0.0) return z;
    double g = fw_stribeck(fc, fs, vs, v);
    double zs = v > 0.0 ? g / s0 : -g / s0;
    return zs + (z - zs) * exp(-h * s0 * fabs(v) / g);
}

long fw_arrival_tick(double t_capture, double latency_s, double control_hz) {
    return (long)ceil((t_capture + latency_s) * control_hz - 1e-9);
}

long fw_capture_tick(double t_capture, double control_hz) {
    return (long)fw_round(t_capture * control_hz);
}

void fw_measured_start(const vsrig_config *c, double q0[2]) {
    for (int j = 0; j < 2; j++)
        q0[j] = fw_counts_to_angle(fw_encoder_counts(c->q0[j], c->cpr), c->cpr);
}
