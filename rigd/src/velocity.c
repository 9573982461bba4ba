/* The rig's velocity estimate, the firmware contract of vsctl-log/1 (docs/log-format.md):
 * v_k = (q_k − q_{k−1})·f_s with v_0 = 0, then the Butterworth low-pass of
 * scipy.signal.butter(order, cutoff, fs) (bilinear transform, pre-warped cutoff) run causally
 * in direct form II transposed from zero state at tick 0.  The design follows scipy's steps
 * (buttap, lp2lp_zpk, bilinear_zpk, zpk2tf) in C99 complex arithmetic. */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "fw.h"

#define FW_PI 3.141592653589793

int fw_butterworth(int order, double cutoff_hz, double fs, fw_filter *f) {
    if (order < 1 || order > FW_MAX_ORDER || !(cutoff_hz > 0.0 && cutoff_hz < fs / 2.0))
        return -1;
    double wn = cutoff_hz / (fs / 2);
    double complex p[FW_MAX_ORDER];
    for (int i = 0; i < order; i++) {
        double m = (double)(-order + 1 + 2 * i);
        p[i] = -cexp(I * (FW_PI * m / (2 * order)));
    }
    double wo = 2 * 2.0 * tan(FW_PI * wn / 2.0);
    for (int i = 0; i < order; i++) p[i] = wo * p[i];
    double k = pow(wo, order);
    double fs2 = 2.0 * 2.0;
    double complex pz[FW_MAX_ORDER], den = 1.0;
    for (int i = 0; i < order; i++) {
        pz[i] = (fs2 + p[i]) / (fs2 - p[i]);
        den *= fs2 - p[i];
    }
    double kz = k * creal(1.0 / den);
    /* b = kz · poly(-1 × order): binomial coefficients; a = real(poly(pz)) */
    double binom[FW_MAX_ORDER + 1] = {1.0};
    double complex a[FW_MAX_ORDER + 1] = {1.0};
    for (int n = 1; n <= order; n++) {
        for (int i = n; i >= 1; i--) {
            binom[i] = binom[i] + binom[i - 1];
            a[i] = a[i] + (-pz[n - 1]) * a[i - 1];
        }
    }
    memset(f, 0, sizeof *f);
    f->n = order;
    f->fs = fs;
    double a0 = creal(a[0]);
    for (int i = 0; i <= order; i++) {
        f->b[i] = kz * binom[i] / a0;
        f->a[i] = creal(a[i]) / a0;
    }
    return 0;
}

static double df2t(const fw_filter *f, double *z, double x) {
    double y = f->b[0] * x + z[0];
    int n = f->n;
    for (int i = 0; i < n - 1; i++) z[i] = f->b[i + 1] * x + z[i + 1] - f->a[i + 1] * y;
    z[n - 1] = f->b[n] * x - f->a[n] * y;
    return y;
}

void fw_velocity_step(const fw_filter *f, fw_filter_state *s, const double q[2],
                      double qd[2]) {
    double v[2] = {0.0, 0.0};
    if (s->started) {
        v[0] = (q[0] - s->q_prev[0]) * f->fs;
        v[1] = (q[1] - s->q_prev[1]) * f->fs;
    }
    qd[0] = df2t(f, s->z[0], v[0]);
    qd[1] = df2t(f, s->z[1], v[1]);
    s->q_prev[0] = q[0], s->q_prev[1] = q[1];
    s->started = 1;
}
