/* rkf45_ref.c -- the drillsweep RKF45 loop written in plain C, as a speed reference.
 *
 * A line-by-line mirror of drillsweep/_kernel.py: the same right-hand side (Eqs 12-15, friction
 * sign per MODEL-NOTES §2, Eq 15 as printed or continuous), the same Fehlberg tableau with local
 * extrapolation, the same error norm (RMS of err / (atol + rtol max(|y|, |y_new|))), the same
 * controller (SAFETY 0.9, FAC_MIN 0.2, FAC_MAX 5, exponent -1/5, no growth right after a
 * rejection, max step) and the same streaming observers (observe() with cubic-Hermite extrema,
 * peak ring buffers, stick / contact-loss time, flags). Floating-point expressions keep the
 * Python evaluation order, so with -O2 (no FMA contraction on baseline x86-64) the results should
 * agree with numba to the last bit.
 *
 * Build:  cc -O2 -o rkf45_ref rkf45_ref.c -lm   (benchmarks/bench_kernel.py does this)
 * GCC contracts a*b+c into FMA when the target has it (-march=native) unless -ffp-contract=off;
 * the results then differ from numba's in the last bits and the step counts by a few.
 * Input on stdin (whitespace separated):
 *   20 parameters in the P_* layout of _kernel.py (drillsweep.simulate.kernel_params),
 *   x0 xdot0 phi0 phidot0  t_end t_transient rtol atol h_max max_steps stick_thr max_peaks
 * Options: --no-observers  skip observe() (for information only; not equal work)
 *          --repeat N      run the integration N times, report the best wall time
 * Output: "key value..." lines: status, accepted, rejected, rhs, y_final, obs (N_OBS values),
 *         ns_total (best run), ns_per_step.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* parameter vector layout (P_*) */
enum { P_INV_M_A, P_C_A, P_K_A, P_K_C, P_F_0, P_INV_I_T, P_C_T, P_K_T, P_OMEGA, P_PHI_MR0,
       P_FRIC_ARM, P_CUT, P_S_0, P_N_B, P_MU_E, P_MU_D, P_TAU, P_EPS, P_ETA, P_CONTINUOUS,
       N_PARAMS };
/* observer vector layout (O_*) */
enum { O_X_MAX, O_X_MIN, O_XD_MAX, O_XD_MIN, O_PD_MAX, O_PD_MIN, O_TW_MAX, O_TW_MIN, O_TW_INT,
       O_STICK_TIME, O_LOSS_TIME, O_STICK_FLAG, O_BOUNCE_FLAG, O_N_ACCEPTED, O_N_REJECTED,
       O_N_PEAKS_X, O_N_PEAKS_PD, O_X_PEAK_MAX, O_PD_PEAK_MAX, O_WINDOW, O_T_FINAL, O_H_MIN,
       O_H_MAX, O_N_RHS, N_OBS };
enum { STATUS_OK, STATUS_MAX_STEPS, STATUS_STEP_TOO_SMALL, STATUS_NONFINITE };

/* Runge-Kutta-Fehlberg 4(5) tableau, as in _kernel.py */
static const double C2 = 1.0 / 4.0, C3 = 3.0 / 8.0, C4 = 12.0 / 13.0, C5 = 1.0, C6 = 1.0 / 2.0;
static const double A21 = 1.0 / 4.0;
static const double A31 = 3.0 / 32.0, A32 = 9.0 / 32.0;
static const double A41 = 1932.0 / 2197.0, A42 = -7200.0 / 2197.0, A43 = 7296.0 / 2197.0;
static const double A51 = 439.0 / 216.0, A52 = -8.0, A53 = 3680.0 / 513.0, A54 = -845.0 / 4104.0;
static const double A61 = -8.0 / 27.0, A62 = 2.0, A63 = -3544.0 / 2565.0, A64 = 1859.0 / 4104.0,
                    A65 = -11.0 / 40.0;
static const double B1 = 16.0 / 135.0, B3 = 6656.0 / 12825.0, B4 = 28561.0 / 56430.0,
                    B5 = -9.0 / 50.0, B6 = 2.0 / 55.0;
static const double BH1 = 25.0 / 216.0, BH3 = 1408.0 / 2565.0, BH4 = 2197.0 / 4104.0,
                    BH5 = -1.0 / 5.0, BH6 = 0.0;
#define E1 (B1 - BH1)
#define E3 (B3 - BH3)
#define E4 (B4 - BH4)
#define E5 (B5 - BH5)
#define E6 (B6 - BH6)

static const double SAFETY = 0.9, FAC_MIN = 0.2, FAC_MAX = 5.0, ERR_EXPONENT = -0.2;
static const double TWO_OVER_PI = 2.0 / 3.14159265358979323846;
static const double UNIT_ROUNDOFF = 2.220446049250313e-16;

static inline double dmax(double a, double b) { return a > b ? a : b; }
static inline double dmin(double a, double b) { return a < b ? a : b; }

static inline double friction(double phi_dot, double mu_e, double mu_d, double tau, double eps)
{
    return TWO_OVER_PI * atan(eps * phi_dot) * ((mu_e - mu_d) / (1.0 + tau * fabs(phi_dot)) + mu_d);
}

static inline void contact(double x, double phi, double phi_dot, const double *p,
                           double *force, double *torque)
{
    double g = x - p[P_S_0] * sin(p[P_N_B] * phi);
    double eta = p[P_ETA];
    if (g <= -eta) { *force = 0.0; *torque = 0.0; return; }
    double f = friction(phi_dot, p[P_MU_E], p[P_MU_D], p[P_TAU], p[P_EPS]);
    double k_c = p[P_K_C];
    if (g >= eta) {
        *force = k_c * g;
        *torque = *force * (p[P_FRIC_ARM] * f + p[P_CUT]);
        return;
    }
    double half_band = 0.5 * (g + eta);
    *force = k_c * half_band;
    if (p[P_CONTINUOUS] != 0.0)
        *torque = *force * (p[P_FRIC_ARM] * f + p[P_CUT]);
    else
        *torque = k_c * (p[P_FRIC_ARM] * eta * f + p[P_CUT] * half_band);
}

static inline void rhs(double t, double x, double x_dot, double phi, double phi_dot,
                       const double *p, double *d)
{
    double force, torque;
    contact(x, phi, phi_dot, p, &force, &torque);
    double phi_mr = p[P_PHI_MR0] + p[P_OMEGA] * t;
    d[0] = x_dot;
    d[1] = (p[P_F_0] - p[P_C_A] * x_dot - p[P_K_A] * x - force) * p[P_INV_M_A];
    d[2] = phi_dot;
    d[3] = (-p[P_C_T] * phi_dot - p[P_K_T] * (phi - phi_mr) - torque) * p[P_INV_I_T];
}

/* One attempt from (t, y) with k1 known: n = 5th-order solution, e = 5th minus 4th order. */
static inline void rkf45_attempt(double t, const double *y, const double *k1, double h,
                                 const double *p, double *n, double *e)
{
    double k2[4], k3[4], k4[4], k5[4], k6[4];
    rhs(t + C2 * h, y[0] + h * A21 * k1[0], y[1] + h * A21 * k1[1],
        y[2] + h * A21 * k1[2], y[3] + h * A21 * k1[3], p, k2);
#define S3(c) (y[c] + h * (A31 * k1[c] + A32 * k2[c]))
    rhs(t + C3 * h, S3(0), S3(1), S3(2), S3(3), p, k3);
#define S4(c) (y[c] + h * (A41 * k1[c] + A42 * k2[c] + A43 * k3[c]))
    rhs(t + C4 * h, S4(0), S4(1), S4(2), S4(3), p, k4);
#define S5(c) (y[c] + h * (A51 * k1[c] + A52 * k2[c] + A53 * k3[c] + A54 * k4[c]))
    rhs(t + C5 * h, S5(0), S5(1), S5(2), S5(3), p, k5);
#define S6(c) (y[c] + h * (A61 * k1[c] + A62 * k2[c] + A63 * k3[c] + A64 * k4[c] + A65 * k5[c]))
    rhs(t + C6 * h, S6(0), S6(1), S6(2), S6(3), p, k6);
    for (int c = 0; c < 4; c++) {
        n[c] = y[c] + h * (B1 * k1[c] + B3 * k3[c] + B4 * k4[c] + B5 * k5[c] + B6 * k6[c]);
        e[c] = h * (E1 * k1[c] + E3 * k3[c] + E4 * k4[c] + E5 * k5[c] + E6 * k6[c]);
    }
}

static inline double scaled(double err, double a, double b, double rtol, double atol)
{
    double s = err / (atol + rtol * dmax(fabs(a), fabs(b)));
    return s * s;
}

static inline double error_norm(const double *e, const double *y, const double *n,
                                double rtol, double atol)
{
    double s = (scaled(e[0], y[0], n[0], rtol, atol) + scaled(e[1], y[1], n[1], rtol, atol)
                + scaled(e[2], y[2], n[2], rtol, atol) + scaled(e[3], y[3], n[3], rtol, atol));
    return sqrt(0.25 * s);
}

static inline double hermite(double theta, double h, double a, double da, double b, double db)
{
    double t2 = theta * theta;
    double t3 = t2 * theta;
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * a + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * b + (t3 - t2) * h * db);
}

static void hermite_extremum(double h, double a, double da, double b, double db,
                             double *theta_out, double *value)
{
    double qa = 6.0 * (a - b) + 3.0 * h * (da + db);
    double qb = -6.0 * (a - b) - 4.0 * h * da - 2.0 * h * db;
    double qc = h * da;
    double theta = -1.0;
    if (fabs(qa) < 1e-300) {
        if (qb != 0.0) theta = -qc / qb;
    } else {
        double disc = qb * qb - 4.0 * qa * qc;
        if (disc >= 0.0) {
            double sq = sqrt(disc);
            double q = qb >= 0.0 ? -0.5 * (qb + sq) : -0.5 * (qb - sq);
            double r1 = q / qa;
            double r2 = q != 0.0 ? qc / q : -1.0;
            theta = (0.0 <= r1 && r1 <= 1.0) ? r1 : r2;
        }
    }
    if (!(0.0 <= theta && theta <= 1.0)) {
        if (fabs(da) < fabs(db)) { *theta_out = 0.0; *value = a; }
        else { *theta_out = 1.0; *value = b; }
        return;
    }
    *theta_out = theta;
    *value = hermite(theta, h, a, da, b, db);
}

static inline void extrema(double *obs, const double *s, double tw)
{
    obs[O_X_MAX] = dmax(obs[O_X_MAX], s[0]);
    obs[O_X_MIN] = dmin(obs[O_X_MIN], s[0]);
    obs[O_XD_MAX] = dmax(obs[O_XD_MAX], s[1]);
    obs[O_XD_MIN] = dmin(obs[O_XD_MIN], s[1]);
    obs[O_PD_MAX] = dmax(obs[O_PD_MAX], s[3]);
    obs[O_PD_MIN] = dmin(obs[O_PD_MIN], s[3]);
    obs[O_TW_MAX] = dmax(obs[O_TW_MAX], tw);
    obs[O_TW_MIN] = dmin(obs[O_TW_MIN], tw);
}

static void observe(double t0, double h, const double *s0, const double *d0, const double *s1,
                    const double *d1, const double *p, double t_transient, double stick_thr,
                    double *obs, double *peaks_x, double *peaks_pd, long n_peaks)
{
    double t1 = t0 + h;
    if (t1 < t_transient) return;
    double ta = dmax(t0, t_transient);
    double dt_in = t1 - ta;
    double omega = p[P_OMEGA];
    double eta = p[P_ETA];
    int first = obs[O_WINDOW] == 0.0 && t0 < t_transient;
    double tw1 = p[P_PHI_MR0] + omega * t1 - s1[2];
    double tw0 = p[P_PHI_MR0] + omega * t0 - s0[2];
    double g0 = s0[0] - p[P_S_0] * sin(p[P_N_B] * s0[2]);
    double g1 = s1[0] - p[P_S_0] * sin(p[P_N_B] * s1[2]);
    if (obs[O_WINDOW] == 0.0 && t0 >= t_transient) extrema(obs, s0, tw0);
    extrema(obs, s1, tw1);
    static const int comps[3] = {0, 1, 3};
    for (int k = 0; k < 3; k++) {
        int comp = comps[k];
        int i_max = comp == 0 ? O_X_MAX : (comp == 1 ? O_XD_MAX : O_PD_MAX);
        int i_min = i_max + 1;
        double theta, v;
        if (d0[comp] > 0.0 && d1[comp] <= 0.0) {
            hermite_extremum(h, s0[comp], d0[comp], s1[comp], d1[comp], &theta, &v);
            if (t0 + theta * h >= t_transient) {
                obs[i_max] = dmax(obs[i_max], v);
                if (comp == 0) {
                    peaks_x[(long)obs[O_N_PEAKS_X] % n_peaks] = v;   /* n_peaks >= 1 */
                    obs[O_N_PEAKS_X] += 1.0;
                    obs[O_X_PEAK_MAX] = dmax(obs[O_X_PEAK_MAX], v);
                } else if (comp == 3) {
                    peaks_pd[(long)obs[O_N_PEAKS_PD] % n_peaks] = v;
                    obs[O_N_PEAKS_PD] += 1.0;
                    obs[O_PD_PEAK_MAX] = dmax(obs[O_PD_PEAK_MAX], v);
                }
            }
        } else if (d0[comp] < 0.0 && d1[comp] >= 0.0) {
            hermite_extremum(h, s0[comp], d0[comp], s1[comp], d1[comp], &theta, &v);
            if (t0 + theta * h >= t_transient) obs[i_min] = dmin(obs[i_min], v);
        }
    }
    double stuck1 = fabs(s1[3]) < stick_thr ? 1.0 : 0.0;
    double loose1 = g1 < -eta ? 1.0 : 0.0;
    double stuck0, loose0, twa;
    if (first) {
        stuck0 = stuck1; loose0 = loose1; twa = tw1;
    } else {
        stuck0 = fabs(s0[3]) < stick_thr ? 1.0 : 0.0;
        loose0 = g0 < -eta ? 1.0 : 0.0;
        twa = tw0;
    }
    obs[O_TW_INT] += 0.5 * (twa + tw1) * dt_in;
    obs[O_STICK_TIME] += 0.5 * (stuck0 + stuck1) * dt_in;
    obs[O_LOSS_TIME] += 0.5 * (loose0 + loose1) * dt_in;
    if (stuck1 > 0.0) obs[O_STICK_FLAG] = 1.0;
    if (loose1 > 0.0) obs[O_BOUNCE_FLAG] = 1.0;
    obs[O_WINDOW] += dt_in;
}

static void init_obs(double *obs)
{
    for (int i = 0; i < N_OBS; i++) obs[i] = 0.0;
    obs[O_X_MAX] = obs[O_XD_MAX] = obs[O_PD_MAX] = obs[O_TW_MAX] = -INFINITY;
    obs[O_X_PEAK_MAX] = obs[O_PD_PEAK_MAX] = -INFINITY;
    obs[O_X_MIN] = obs[O_XD_MIN] = obs[O_PD_MIN] = obs[O_TW_MIN] = obs[O_H_MIN] = INFINITY;
}

static int finite4(const double *d)
{
    return isfinite(d[0]) && isfinite(d[1]) && isfinite(d[2]) && isfinite(d[3]);
}

static int integrate(const double *p, const double *y_init, double t_end, double t_transient,
                     double rtol, double atol, double h_max, long max_steps, double stick_thr,
                     double *obs, double *peaks_x, double *peaks_pd, long n_peaks,
                     double *y_final, int observers)
{
    double s0[4], d0[4], s1[4], d1[4], n[4], e[4];
    init_obs(obs);
    for (int c = 0; c < 4; c++) s0[c] = y_init[c];
    double t = 0.0;
    rhs(t, s0[0], s0[1], s0[2], s0[3], p, d0);
    long n_rhs = 1;
    double h;
    {   /* first guess as in _kernel.integrate with h_init = 0 */
        double num = 0.0, den = 0.0;
        for (int c = 0; c < 4; c++) {
            double sc = atol + rtol * fabs(s0[c]);
            num += (s0[c] / sc) * (s0[c] / sc);
            den += (d0[c] / sc) * (d0[c] / sc);
        }
        h = (num > 1e-10 && den > 1e-10) ? 0.01 * sqrt(num / den) : 1e-6;
    }
    h = dmin(dmin(h, h_max), t_end);
    long n_acc = 0, n_rej = 0;
    int status = STATUS_OK;
    int rejected_last = 0;
    if (!finite4(d0)) status = STATUS_NONFINITE;
    while (status == STATUS_OK && t < t_end) {
        if (n_acc + n_rej >= max_steps) { status = STATUS_MAX_STEPS; break; }
        int last = 0;
        if (t + h >= t_end) { h = t_end - t; last = 1; }
        if (h < 16.0 * UNIT_ROUNDOFF * dmax(fabs(t), 1.0)) { status = STATUS_STEP_TOO_SMALL; break; }
        rkf45_attempt(t, s0, d0, h, p, n, e);
        n_rhs += 5;
        double err = error_norm(e, s0, n, rtol, atol);
        if (!isfinite(err)) { n_rej++; h *= FAC_MIN; rejected_last = 1; continue; }
        if (err > 1.0) {
            n_rej++;
            h *= dmax(FAC_MIN, SAFETY * pow(err, ERR_EXPONENT));
            rejected_last = 1;
            continue;
        }
        double t_new = last ? t_end : t + h;
        for (int c = 0; c < 4; c++) s1[c] = n[c];
        rhs(t_new, n[0], n[1], n[2], n[3], p, d1);
        n_rhs++;
        if (!finite4(d1)) { status = STATUS_NONFINITE; break; }
        n_acc++;
        obs[O_H_MIN] = dmin(obs[O_H_MIN], h);
        obs[O_H_MAX] = dmax(obs[O_H_MAX], h);
        if (observers && t + h >= t_transient)
            observe(t, h, s0, d0, s1, d1, p, t_transient, stick_thr, obs, peaks_x, peaks_pd,
                    n_peaks);
        t = t_new;
        for (int c = 0; c < 4; c++) { s0[c] = s1[c]; d0[c] = d1[c]; }
        double fac = err == 0.0 ? FAC_MAX
                                : dmin(FAC_MAX, dmax(FAC_MIN, SAFETY * pow(err, ERR_EXPONENT)));
        if (rejected_last) fac = dmin(fac, 1.0);
        rejected_last = 0;
        h = dmin(h * fac, h_max);
    }
    for (int c = 0; c < 4; c++) y_final[c] = s0[c];
    obs[O_T_FINAL] = t;
    obs[O_N_ACCEPTED] = (double)n_acc;
    obs[O_N_REJECTED] = (double)n_rej;
    obs[O_N_RHS] = (double)n_rhs;
    return status;
}

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

static int read_doubles(double *v, int count)
{
    for (int i = 0; i < count; i++)
        if (scanf("%lf", &v[i]) != 1) return 0;
    return 1;
}

int main(int argc, char **argv)
{
    int observers = 1;
    long repeat = 1;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--no-observers") == 0) observers = 0;
        else if (strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) repeat = atol(argv[++i]);
        else { fprintf(stderr, "usage: %s [--no-observers] [--repeat N] < input\n", argv[0]); return 2; }
    }
    double p[N_PARAMS], y_init[4], set[8];
    if (!read_doubles(p, N_PARAMS) || !read_doubles(y_init, 4) || !read_doubles(set, 8)) {
        fprintf(stderr, "error: expected %d parameters, 4 initial values and 8 settings on stdin\n",
                N_PARAMS);
        return 2;
    }
    double t_end = set[0], t_transient = set[1], rtol = set[2], atol = set[3], h_max = set[4];
    long max_steps = (long)set[5];
    double stick_thr = set[6];
    long n_peaks = (long)set[7];
    if (n_peaks < 1 || repeat < 1) { fprintf(stderr, "error: max_peaks and repeat must be >= 1\n"); return 2; }
    double *peaks_x = malloc(sizeof(double) * n_peaks), *peaks_pd = malloc(sizeof(double) * n_peaks);
    double obs[N_OBS], y_final[4];
    double best = INFINITY;
    int status = 0;
    for (long r = 0; r < repeat; r++) {
        for (long i = 0; i < n_peaks; i++) peaks_x[i] = peaks_pd[i] = NAN;
        double start = now_ns();
        status = integrate(p, y_init, t_end, t_transient, rtol, atol, h_max, max_steps, stick_thr,
                           obs, peaks_x, peaks_pd, n_peaks, y_final, observers);
        double dt = now_ns() - start;
        if (dt < best) best = dt;
    }
    printf("status %d\n", status);
    printf("accepted %.0f\nrejected %.0f\nrhs %.0f\n", obs[O_N_ACCEPTED], obs[O_N_REJECTED],
           obs[O_N_RHS]);
    printf("y_final %.17g %.17g %.17g %.17g\n", y_final[0], y_final[1], y_final[2], y_final[3]);
    printf("obs");
    for (int i = 0; i < N_OBS; i++) printf(" %.17g", obs[i]);
    printf("\nns_total %.0f\nns_per_step %.3f\n", best, best / obs[O_N_ACCEPTED]);
    free(peaks_x);
    free(peaks_pd);
    return 0;
}
