/* The explicit Runge-Kutta method of Dormand and Prince of order 8 with the error estimators of
 * orders 5 and 3 and the dense output of order 7: E. Hairer, S. P. Norsett, G. Wanner, Solving
 * Ordinary Differential Equations I, 2nd ed., Springer 1993, Sec. II.5 (the method
 * and the combined error estimate err = err5^2 / sqrt(err5^2 + 0.01 err3^2)), Sec. II.6 (its
 * continuous extension) and Sec. II.4 (the starting step size); step-size control with safety
 * 0.9 and factors in [0.2, 10]; the stiffness test of Sec. IV.2 (h |lambda| estimated from the
 * last two stages). Written in C around a casadi-generated right-hand side.
 *
 * Compiled by pvs_verify/native.py together with
 *   - the casadi-generated system (function pvs_rhs: (t, x, p) -> (x_dot, q_dot)),
 *   - dop853_tables.h, the coefficient tables (written from the public attributes of
 *     scipy.integrate.DOP853, which hold the method's published coefficients),
 * and the macros PVS_NX (states), PVS_NQ (integrals), PVS_SZ_W, PVS_SZ_IW (casadi work sizes).
 * The integrals q are integrated as extra states and take part in the error control.
 */
#include <math.h>
#include <string.h>

#include "dop853_tables.h"
#include "pvs_hook.h"
#include "pvs_status.h"

#define N (PVS_NX + PVS_NQ)

typedef long long pvs_int;
int pvs_rhs(const double **arg, double **res, pvs_int *iw, double *w, int mem);

static void rhs(double t, const double *y, const double *p, double *dy, long *nfev) {
    double w[PVS_SZ_W + 1];
    pvs_int iw[PVS_SZ_IW + 1];
    const double *arg[3] = {&t, y, p};
    double *res[2] = {dy, dy + PVS_NX};
    pvs_rhs(arg, res, iw, w, 0);
    ++*nfev;
}

/* Stages from..to-1 of the tableau: K[s] = f(t + c_s h, y + h sum_j a_sj K[j]); tmp keeps the
 * argument of the last one (the stiffness test uses it). */
static void stages(int from, int to, double t, double h, const double *y, const double *p,
                   double K[][N], double *tmp, long *nfev) {
    for (int s = from; s < to; ++s) {
        for (int i = 0; i < N; ++i) {
            double dy = 0.0;
            for (int j = 0; j < s; ++j) dy += K[j][i] * DOP_A[s][j];
            tmp[i] = y[i] + h * dy;
        }
        rhs(t + DOP_C[s] * h, tmp, p, K[s], nfev);
    }
}

static double rms(const double *v) {
    double s = 0.0;
    for (int i = 0; i < N; ++i) s += v[i] * v[i];
    return sqrt(s / N);
}

static int finite(const double *v) {
    for (int i = 0; i < N; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* Integrate from t_out[0] with state x0 (length N) to every t_out[k], k < n_out (increasing).
 * out receives n_out rows of N values. stats: nsteps, nfev, nreject, stiff (1 once the
 * stiffness test found h |lambda| > 6.1 on 15 accepted steps with fewer than 6 in a row below
 * it: a stiff method would need far fewer steps). Returns the number of rows written; *status
 * is one of pvs_status.h: PVS_NONFINITE when the start is not finite, or when the step size
 * fell below the rounding limit while retrying non-finite stages, else PVS_STEP_UNDERFLOW.
 * hook (or NULL) may end the run at a row (pvs_hook.h). */
int pvs_integrate(const double *x0, const double *p, int n_out, const double *t_out,
                  double rtol, double atol, long max_steps, double *out,
                  long *stats, int *status, const pvs_row_hook *hook) {
    double y[N], y_new[N], f[N], f_new[N], K[DOP_STAGES_EXTENDED][N], tmp[N], scale[N];
    double e5[N], e3[N], F[DOP_POWER][N];
    long nsteps = 0, nfev = 0, nreject = 0;
    int stiff_count = 0, nonstiff_count = 0, last_nonfinite = 0, stiff = 0;
    double t = t_out[0], t_end = t_out[n_out - 1];
    int k = 1;
    *status = 0;
    memcpy(y, x0, sizeof y);
    memcpy(out, y, sizeof y);
    if (PVS_ROW_ENDS(hook, 0, out) || n_out == 1) goto done;

    rhs(t, y, p, f, &nfev);
    if (!finite(f)) { *status = PVS_NONFINITE; goto done; }
    /* Initial step (Hairer's rule, as scipy's select_initial_step, order 7). */
    double h_abs;
    {
        for (int i = 0; i < N; ++i) scale[i] = atol + fabs(y[i]) * rtol;
        for (int i = 0; i < N; ++i) tmp[i] = y[i] / scale[i];
        double d0 = rms(tmp);
        for (int i = 0; i < N; ++i) tmp[i] = f[i] / scale[i];
        double d1 = rms(tmp);
        double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
        if (h0 > t_end - t) h0 = t_end - t;
        for (int i = 0; i < N; ++i) tmp[i] = y[i] + h0 * f[i];
        rhs(t + h0, tmp, p, f_new, &nfev);
        for (int i = 0; i < N; ++i) tmp[i] = (f_new[i] - f[i]) / scale[i];
        double d2 = rms(tmp) / h0;
        double dm = d1 > d2 ? d1 : d2;
        double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3)
                                                 : pow(0.01 / dm, 1.0 / 8.0);
        h_abs = fmin(fmin(100 * h0, h1), t_end - t);
    }

    while (k < n_out) {
        if (nsteps >= max_steps) { *status = PVS_MAX_STEPS; break; }
        double min_step = 10 * fabs(nextafter(t, INFINITY) - t);
        int accepted = 0, rejected = 0;
        double h = 0.0, err = 0.0;
        while (!accepted) {
            if (h_abs < min_step) {
                *status = last_nonfinite ? PVS_NONFINITE : PVS_STEP_UNDERFLOW;
                goto done;
            }
            h = h_abs;
            double t_new = t + h;
            if (t_new > t_end) { t_new = t_end; h = t_new - t; h_abs = fabs(h); }
            memcpy(K[0], f, sizeof f);
            stages(1, DOP_STAGES, t, h, y, p, K, tmp, &nfev);
            for (int i = 0; i < N; ++i) {
                double dy = 0.0;
                for (int j = 0; j < DOP_STAGES; ++j) dy += K[j][i] * DOP_B[j];
                y_new[i] = y[i] + h * dy;
            }
            rhs(t + h, y_new, p, f_new, &nfev);
            memcpy(K[DOP_STAGES], f_new, sizeof f_new);
            if (!finite(y_new) || !finite(f_new)) {
                h_abs *= 0.2;                    /* treat as a failed step, try smaller */
                rejected = 1;
                last_nonfinite = 1;
                ++nreject;
                continue;
            }
            double n5 = 0.0, n3 = 0.0;
            for (int i = 0; i < N; ++i) {
                scale[i] = atol + fmax(fabs(y[i]), fabs(y_new[i])) * rtol;
                double a5 = 0.0, a3 = 0.0;
                for (int j = 0; j <= DOP_STAGES; ++j) {
                    a5 += K[j][i] * DOP_E5[j];
                    a3 += K[j][i] * DOP_E3[j];
                }
                e5[i] = a5 / scale[i];
                e3[i] = a3 / scale[i];
                n5 += e5[i] * e5[i];
                n3 += e3[i] * e3[i];
            }
            last_nonfinite = 0;
            err = (n5 == 0.0 && n3 == 0.0) ? 0.0 : fabs(h) * n5 / sqrt((n5 + 0.01 * n3) * N);
            if (err < 1.0) {
                double factor = err == 0.0 ? 10.0 : fmin(10.0, 0.9 * pow(err, -1.0 / 8.0));
                if (rejected) factor = fmin(1.0, factor);
                h_abs *= factor;
                accepted = 1;
            } else {
                h_abs *= fmax(0.2, 0.9 * pow(err, -1.0 / 8.0));
                rejected = 1;
                ++nreject;
            }
        }
        ++nsteps;
        /* Stiffness test: the last stage (c = 1) and f(t + h, y_new) estimate h |lambda|. */
        {
            double num = 0.0, den = 0.0;
            for (int i = 0; i < N; ++i) {
                num += (f_new[i] - K[DOP_STAGES - 1][i]) * (f_new[i] - K[DOP_STAGES - 1][i]);
                den += (y_new[i] - tmp[i]) * (y_new[i] - tmp[i]);
            }
            if (den > 0.0 && fabs(h) * sqrt(num / den) > 6.1) {
                nonstiff_count = 0;
                if (++stiff_count == 15) stiff = 1;
            } else if (++nonstiff_count == 6) {
                stiff_count = 0;
            }
        }
        double t_new = t + h;
        if (k < n_out && t_out[k] <= t_new) {
            /* Dense output on [t, t_new]: three extra stages, then the interpolant. */
            stages(DOP_STAGES + 1, DOP_STAGES_EXTENDED, t, h, y, p, K, tmp, &nfev);
            for (int i = 0; i < N; ++i) {
                double dy = y_new[i] - y[i];
                F[0][i] = dy;
                F[1][i] = h * K[0][i] - dy;
                F[2][i] = 2 * dy - h * (f_new[i] + K[0][i]);
                for (int r = 0; r < DOP_POWER - 3; ++r) {
                    double acc = 0.0;
                    for (int j = 0; j < DOP_STAGES_EXTENDED; ++j) acc += DOP_D[r][j] * K[j][i];
                    F[3 + r][i] = h * acc;
                }
            }
            while (k < n_out && t_out[k] <= t_new) {
                double x = (t_out[k] - t) / h;
                double *row = out + (long)k * N;
                for (int i = 0; i < N; ++i) {
                    double v = 0.0;
                    for (int r = DOP_POWER - 1, m = 0; r >= 0; --r, ++m) {
                        v += F[r][i];
                        v *= (m % 2 == 0) ? x : 1.0 - x;
                    }
                    row[i] = v + y[i];
                }
                if (t_out[k] == t_new) memcpy(row, y_new, sizeof y_new);
                ++k;
                if (PVS_ROW_ENDS(hook, k - 1, row)) goto done;
            }
        }
        t = t_new;
        memcpy(y, y_new, sizeof y);
        memcpy(f, f_new, sizeof f);
    }
done:
    stats[0] = nsteps;
    stats[1] = nfev;
    stats[2] = nreject;
    stats[3] = stiff;
    return k;
}
