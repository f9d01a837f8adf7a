/* Variable-order (1-5), variable-step numerical differentiation formulas (NDF, with BDF as the
 * case kappa = 0) in backward-difference form, around a casadi-generated right-hand side and
 * its analytic Jacobian.
 *
 * The method is that of L. F. Shampine and M. W. Reichelt, "The MATLAB ODE suite", SIAM J. Sci.
 * Comput. 18 (1997) 1-22, Sec. 2: the quasi-constant step-size NDFs of orders 1-5 with the
 * efficiency coefficients kappa of their Table 1, the solution kept as backward differences
 * D[j] = nabla^j y_n, the corrector solved for nabla^(k+1) y_(n+1) by a simplified Newton
 * iteration, the local error estimated from that difference, and a change of step size by the
 * difference matrices R(rho) U of their eq. (2.7). The Newton iteration's convergence test is
 * the rate-based one of E. Hairer and G. Wanner, Solving Ordinary Differential Equations II,
 * 2nd ed., Sec. IV.8 (eqs. 8.10-8.11).
 *
 * Two properties of our systems are used:
 * - the PVS_NQ integrals feed nothing back (their Jacobian columns are zero), so the Newton
 *   matrix I - c J is block lower triangular: it is factorised on the PVS_NX coupled states,
 *   and the integrals' part of each Newton correction is a substitution;
 * - output is wanted on a grid: the interpolating polynomial of the differences gives the
 *   solution at each grid point inside a step (dense output of order k).
 *
 * Compiled by pvs_verify/native.py with the generated system (pvs_rhs: (t, x, p) -> (x_dot,
 * q_dot); pvs_jacobian: (t, x, p) -> dense column-major Jacobian of both) and the macros
 * PVS_NX, PVS_NQ, PVS_SZ_W, PVS_SZ_IW, PVS_JAC_SZ_W, PVS_JAC_SZ_IW.
 */
#include <math.h>
#include <string.h>

#include "pvs_hook.h"
#include "pvs_status.h"

#define N (PVS_NX + PVS_NQ)
#define NX PVS_NX
#define MAX_ORDER 5
#define NEWTON_MAXITER 4
#define MIN_FACTOR 0.2
#define MAX_FACTOR 10.0

typedef long long pvs_int;
int pvs_rhs(const double **arg, double **res, pvs_int *iw, double *w, int mem);
int pvs_jacobian(const double **arg, double **res, pvs_int *iw, double *w, int mem);

/* Shampine & Reichelt (1997), Table 1: the NDF coefficients kappa_k (kappa_5 = 0: BDF5). */
static const double KAPPA[MAX_ORDER + 1] = {0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0};

typedef struct {
    const double *p;
    long nfev, njev, nlu, nsteps, nreject;
    double gamma[MAX_ORDER + 2], alpha[MAX_ORDER + 2], errconst[MAX_ORDER + 2];
    double jac[N * N];                 /* column-major, as casadi writes it */
    double lu[NX * NX];                /* LU of I - c J_xx, row-major, with pivots */
    int piv[NX];
    double c;                          /* h / alpha_k of the factorised matrix */
} Solver;

static int finite(const double *v, int n) {
    for (int i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static void rhs(Solver *s, double t, const double *y, double *dy) {
    double w[PVS_SZ_W + 1];
    pvs_int iw[PVS_SZ_IW + 1];
    const double *arg[3] = {&t, y, s->p};
    double *res[2] = {dy, dy + NX};
    pvs_rhs(arg, res, iw, w, 0);
    ++s->nfev;
}

static void jacobian(Solver *s, double t, const double *y) {
    double w[PVS_JAC_SZ_W + 1];
    pvs_int iw[PVS_JAC_SZ_IW + 1];
    const double *arg[3] = {&t, y, s->p};
    double *res[1] = {s->jac};
    pvs_jacobian(arg, res, iw, w, 0);
    ++s->njev;
}

/* Factorise I - c J_xx (Gaussian elimination with partial pivoting). Returns 0 if singular. */
static int factorise(Solver *s, double c) {
    double *a = s->lu;
    for (int i = 0; i < NX; ++i)
        for (int j = 0; j < NX; ++j)
            a[i * NX + j] = (i == j) - c * s->jac[j * N + i];
    for (int k = 0; k < NX; ++k) {
        int p = k;
        for (int i = k + 1; i < NX; ++i)
            if (fabs(a[i * NX + k]) > fabs(a[p * NX + k])) p = i;
        s->piv[k] = p;
        if (a[p * NX + k] == 0.0) return 0;
        if (p != k)
            for (int j = 0; j < NX; ++j) {
                double tmp = a[k * NX + j];
                a[k * NX + j] = a[p * NX + j];
                a[p * NX + j] = tmp;
            }
        for (int i = k + 1; i < NX; ++i) {
            double m = a[i * NX + k] /= a[k * NX + k];
            for (int j = k + 1; j < NX; ++j) a[i * NX + j] -= m * a[k * NX + j];
        }
    }
    s->c = c;
    ++s->nlu;
    return 1;
}

/* Solve (I - c J) x = b in place: the coupled block by the LU factors, then the integrals'
 * rows x_q = b_q + c J_qx x_x (their own columns of J are zero). */
static void solve(const Solver *s, double *b) {
    const double *a = s->lu;
    /* Whole rows were swapped in factorise, so the interchanges apply to b first. */
    for (int k = 0; k < NX; ++k) {
        int p = s->piv[k];
        if (p != k) { double tmp = b[k]; b[k] = b[p]; b[p] = tmp; }
    }
    for (int k = 0; k < NX; ++k)
        for (int i = k + 1; i < NX; ++i) b[i] -= a[i * NX + k] * b[k];
    for (int i = NX - 1; i >= 0; --i) {
        double acc = b[i];
        for (int j = i + 1; j < NX; ++j) acc -= a[i * NX + j] * b[j];
        b[i] = acc / a[i * NX + i];
    }
    for (int i = NX; i < N; ++i) {
        double acc = 0.0;
        for (int j = 0; j < NX; ++j) acc += s->jac[j * N + i] * b[j];
        b[i] += s->c * acc;
    }
}

static double rms_scaled(const double *v, const double *scale) {
    double acc = 0.0;
    for (int i = 0; i < N; ++i) {
        double r = v[i] / scale[i];
        acc += r * r;
    }
    return sqrt(acc / N);
}

/* Rescale the differences D[0..order] to a step h_new = rho h (Shampine & Reichelt, eq. 2.7):
 * D[1..k] <- (R(rho) U)^T D[1..k], with R(rho)_ij = prod_(m=0)^(i-1) (m - j rho) / (m + 1) and
 * U = R(1). */
static void rescale(double D[][N], int order, double rho) {
    double R[MAX_ORDER + 1][MAX_ORDER + 1], U[MAX_ORDER + 1][MAX_ORDER + 1];
    double RU[MAX_ORDER + 1][MAX_ORDER + 1], tmp[MAX_ORDER + 1][N];
    for (int j = 0; j <= order; ++j) R[0][j] = U[0][j] = 1.0;
    for (int i = 1; i <= order; ++i)
        for (int j = 0; j <= order; ++j) {
            R[i][j] = R[i - 1][j] * ((i - 1) - j * rho) / i;
            U[i][j] = U[i - 1][j] * ((i - 1) - j * 1.0) / i;
        }
    for (int i = 1; i <= order; ++i)
        for (int j = 1; j <= order; ++j) {
            double acc = 0.0;
            for (int m = 1; m <= order; ++m) acc += R[i][m] * U[m][j];
            RU[i][j] = acc;
        }
    for (int j = 1; j <= order; ++j)
        for (int i = 0; i < N; ++i) {
            double acc = 0.0;
            for (int m = 1; m <= order; ++m) acc += RU[m][j] * D[m][i];
            tmp[j][i] = acc;
        }
    for (int j = 1; j <= order; ++j) memcpy(D[j], tmp[j], sizeof D[j]);
}

/* Starting step for order 1 (Hairer, Norsett, Wanner, Solving ODEs I, Sec. II.4). */
static double initial_step(Solver *s, double t, const double *y, const double *f, double span,
                           double rtol, double atol) {
    double scale[N], y1[N], f1[N], diff[N];
    for (int i = 0; i < N; ++i) scale[i] = atol + rtol * fabs(y[i]);
    double d0 = rms_scaled(y, scale), d1 = rms_scaled(f, scale);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = fmin(h0, span);
    for (int i = 0; i < N; ++i) y1[i] = y[i] + h0 * f[i];
    rhs(s, t + h0, y1, f1);
    for (int i = 0; i < N; ++i) diff[i] = f1[i] - f[i];
    double d2 = rms_scaled(diff, scale) / h0;
    double dm = fmax(d1, d2);
    double h1 = dm <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : sqrt(0.01 / dm);
    return fmin(fmin(100 * h0, h1), span);
}

/* Integrate from t_out[0] with state x0 (length N) to every t_out[k], k < n_out (increasing).
 * out receives n_out rows of N values. stats: nsteps, nfev, njev, nlu, nreject, order at the
 * end. Returns the number of rows written; *status is one of pvs_status.h. hook (or NULL) may
 * end the run at a row (pvs_hook.h). */
int pvs_integrate_bdf(const double *x0, const double *p, int n_out, const double *t_out,
                      double rtol, double atol, long max_steps, double *out, long *stats,
                      int *status, const pvs_row_hook *hook) {
    Solver s = {.p = p};
    double D[MAX_ORDER + 3][N], f[N], y[N], y_pred[N], psi[N], d[N], dy[N], scale[N];
    double t = t_out[0], t_end = t_out[n_out - 1];
    int k = 1, order = 1, n_equal = 0, jac_current, lu_current = 0, last_nonfinite = 0;
    *status = PVS_DONE;
    memcpy(out, x0, sizeof(double) * N);
    for (int j = 1; j <= MAX_ORDER + 1; ++j) {
        s.gamma[j] = s.gamma[j - 1] + 1.0 / j;
        s.alpha[j] = (1.0 - KAPPA[j < MAX_ORDER ? j : MAX_ORDER]) * s.gamma[j];
        s.errconst[j] = KAPPA[j < MAX_ORDER ? j : MAX_ORDER] * s.gamma[j] + 1.0 / (j + 1);
    }
    if (PVS_ROW_ENDS(hook, 0, out) || n_out == 1) goto done;
    memcpy(y, x0, sizeof y);
    rhs(&s, t, y, f);
    if (!finite(f, N)) { *status = PVS_NONFINITE; goto done; }
    double h = initial_step(&s, t, y, f, t_end - t, rtol, atol);
    memset(D, 0, sizeof D);
    memcpy(D[0], y, sizeof y);
    for (int i = 0; i < N; ++i) D[1][i] = h * f[i];
    jacobian(&s, t, y);
    jac_current = 1;
    /* Newton tolerance: a fraction of the error tolerance, never below rounding. */
    double newton_tol = fmax(10 * 2.220446049250313e-16 / rtol, fmin(0.03, sqrt(rtol)));

    while (k < n_out) {
        if (s.nsteps >= max_steps) { *status = PVS_MAX_STEPS; break; }
        double min_step = 10 * fabs(nextafter(t, INFINITY) - t);
        double t_new, err, safety = 0.9;
        int iterations = 0;
        for (;;) {
            if (h < min_step) {
                *status = last_nonfinite ? PVS_NONFINITE : PVS_STEP_UNDERFLOW;
                goto done;
            }
            t_new = t + h;
            if (t_new > t_end) {
                double h_end = t_end - t;
                rescale(D, order, h_end / h);
                h = h_end;
                t_new = t_end;
                n_equal = 0;
                lu_current = 0;
            }
            double c = h / s.alpha[order];
            if (!lu_current || s.c != c) {
                if (!factorise(&s, c)) {
                    /* Singular Newton matrix: a smaller step moves I - cJ towards I. */
                    rescale(D, order, 0.5);
                    h *= 0.5;
                    n_equal = 0;
                    continue;
                }
                lu_current = 1;
            }
            for (int i = 0; i < N; ++i) {
                double acc = 0.0, q = 0.0;
                for (int j = 0; j <= order; ++j) acc += D[j][i];
                for (int j = 1; j <= order; ++j) q += s.gamma[j] * D[j][i];
                y_pred[i] = acc;
                psi[i] = q / s.alpha[order];
                scale[i] = atol + rtol * fabs(acc);
                d[i] = 0.0;
                y[i] = acc;
            }
            /* Simplified Newton iteration for d = nabla^(k+1) y_(n+1):
             * (I - c J) dy = c f(t_new, y) - psi - d. */
            int converged = 0, nonfinite = 0;
            double dy_norm_old = 0.0, rate = 0.0;
            for (iterations = 1; iterations <= NEWTON_MAXITER; ++iterations) {
                rhs(&s, t_new, y, f);
                if (!finite(f, N)) { nonfinite = 1; break; }
                for (int i = 0; i < N; ++i) dy[i] = c * f[i] - psi[i] - d[i];
                solve(&s, dy);
                double dy_norm = rms_scaled(dy, scale);
                if (iterations > 1) {
                    rate = dy_norm / dy_norm_old;
                    /* Hairer & Wanner II, (8.10)-(8.11): stop when the iteration diverges or
                     * cannot reach the tolerance within the remaining iterations. */
                    if (rate >= 1.0 ||
                        pow(rate, NEWTON_MAXITER - iterations) / (1 - rate) * dy_norm > newton_tol)
                        break;
                }
                for (int i = 0; i < N; ++i) {
                    y[i] += dy[i];
                    d[i] += dy[i];
                }
                if (dy_norm == 0.0 ||
                    (iterations > 1 && rate / (1 - rate) * dy_norm < newton_tol)) {
                    converged = 1;
                    break;
                }
                dy_norm_old = dy_norm;
            }
            if (converged && !finite(y, N)) { converged = 0; nonfinite = 1; }
            last_nonfinite = nonfinite;
            if (!converged) {
                if (!jac_current) {                 /* a fresh Jacobian first, same step */
                    jacobian(&s, t, D[0]);
                    jac_current = 1;
                    lu_current = 0;
                    continue;
                }
                rescale(D, order, 0.5);             /* then a smaller step */
                h *= 0.5;
                n_equal = 0;
                lu_current = 0;
                ++s.nreject;
                continue;
            }
            /* Fewer Newton iterations allow a bolder next step. */
            safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + iterations);
            for (int i = 0; i < N; ++i) scale[i] = atol + rtol * fabs(y[i]);
            err = s.errconst[order] * rms_scaled(d, scale);
            if (err > 1.0) {
                double factor = fmax(MIN_FACTOR, safety * pow(err, -1.0 / (order + 1)));
                rescale(D, order, factor);
                h *= factor;
                n_equal = 0;
                lu_current = 0;
                ++s.nreject;
                continue;
            }
            break;
        }
        /* Accepted: the new differences of y_(n+1). */
        ++s.nsteps;
        jac_current = 0;
        for (int i = 0; i < N; ++i) {
            D[order + 2][i] = d[i] - D[order + 1][i];
            D[order + 1][i] = d[i];
        }
        for (int j = order; j >= 0; --j)
            for (int i = 0; i < N; ++i) D[j][i] += D[j + 1][i];
        /* Grid points in (t, t_new]: the polynomial interpolating y_(n+1), ..., y_(n+1-k),
         * y(t_new + x h) = sum_j D[j] prod_(m<j) (x + m) / (m + 1). */
        while (k < n_out && t_out[k] <= t_new) {
            double *row = out + (long)k * N;
            if (t_out[k] == t_new) {
                memcpy(row, D[0], sizeof D[0]);
            } else {
                double x = (t_out[k] - t_new) / h, w = 1.0;
                memcpy(row, D[0], sizeof D[0]);
                for (int j = 1; j <= order; ++j) {
                    w *= (x + (j - 1)) / j;
                    for (int i = 0; i < N; ++i) row[i] += w * D[j][i];
                }
            }
            ++k;
            if (PVS_ROW_ENDS(hook, k - 1, row)) goto done;
        }
        t = t_new;
        if (k >= n_out) break;
        /* Step size and order for the next step, once k + 1 steps of this size were taken. */
        if (++n_equal < order + 1) continue;
        double err_m = order > 1 ? s.errconst[order - 1] * rms_scaled(D[order], scale) : INFINITY;
        double err_p = order < MAX_ORDER ? s.errconst[order + 1] * rms_scaled(D[order + 2], scale)
                                         : INFINITY;
        double fm = err_m == INFINITY ? 0.0 : (err_m == 0.0 ? MAX_FACTOR : pow(err_m, -1.0 / order));
        double f0 = err == 0.0 ? MAX_FACTOR : pow(err, -1.0 / (order + 1));
        double fp = err_p == INFINITY ? 0.0
                  : (err_p == 0.0 ? MAX_FACTOR : pow(err_p, -1.0 / (order + 2)));
        double best = f0;
        int change = 0;
        if (fm > best) { best = fm; change = -1; }
        if (fp > best) { best = fp; change = 1; }
        order += change;
        double factor = fmin(MAX_FACTOR, safety * best);
        rescale(D, order, factor);
        h *= factor;
        n_equal = 0;
        lu_current = 0;
    }
done:
    stats[0] = s.nsteps;
    stats[1] = s.nfev;
    stats[2] = s.njev;
    stats[3] = s.nlu;
    stats[4] = s.nreject;
    stats[5] = order;
    return k;
}
