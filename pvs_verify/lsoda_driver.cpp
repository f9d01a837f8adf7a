/* LSODA (ODEPACK's automatic Adams / BDF switching multistep method, the C++ port in lsoda/,
 * compiled once as lsoda_port.cpp) around the casadi-generated right-hand side, with the
 * interface of dop853.c's pvs_integrate.
 *
 * Compiled by pvs_verify/native.py together with the casadi-generated system (function pvs_rhs:
 * (t, x, p) -> (x_dot, q_dot)) and the macros PVS_NX (states), PVS_NQ (integrals), PVS_SZ_W,
 * PVS_SZ_IW, PVS_JAC_SZ_W, PVS_JAC_SZ_IW (casadi work sizes; pvs_jacobian: the dense Jacobian
 * of both, column-major). The integrals q are integrated as extra states and take part in
 * the error control. A multistep method's local error involves only derivatives of the solution,
 * so a fast but settled mode (the alpha-beta observer's, |lambda| = 12 1/s) does not hold its
 * step down as it holds an explicit Runge-Kutta method's.
 */
#include <cmath>
#include <vector>

#include "lsoda_port.h"

#define N (PVS_NX + PVS_NQ)

typedef long long pvs_int;
extern "C" int pvs_rhs(const double **arg, double **res, pvs_int *iw, double *w, int mem);
extern "C" int pvs_jacobian(const double **arg, double **res, pvs_int *iw, double *w, int mem);

namespace {

struct Problem {
    const double *p;
    long nfev;
};

void rhs(double t, double *y, double *dy, void *data) {
    Problem *pr = static_cast<Problem *>(data);
    double w[PVS_SZ_W + 1];
    pvs_int iw[PVS_SZ_IW + 1];
    const double *arg[3] = {&t, y, pr->p};
    double *res[2] = {dy, dy + PVS_NX};
    pvs_rhs(arg, res, iw, w, 0);
    ++pr->nfev;
}

/* The analytic Jacobian (casadi), for LSODA's BDF iteration, in place of N difference
 * quotients. */
void jacobian(double t, double *y, double *jac, void *data) {
    Problem *pr = static_cast<Problem *>(data);
    double w[PVS_JAC_SZ_W + 1];
    pvs_int iw[PVS_JAC_SZ_IW + 1];
    const double *arg[3] = {&t, y, pr->p};
    double *res[1] = {jac};
    pvs_jacobian(arg, res, iw, w, 0);
}

}  // namespace

/* Integrate from t_out[0] with state x0 (length N) to every t_out[k], k < n_out (increasing).
 * out receives n_out rows of N values (LSODA's Nordsieck interpolation at each t_out[k]).
 * stats: nsteps, nfev, njev (analytic Jacobians), method of the last step (1 Adams, 2 BDF).
 * Returns the number of rows written; *status is 0 (done), -1 (non-finite state or
 * LSODA failed: repeated error-test or corrector failures, step-size underflow), -2 (max_steps
 * reached). */
extern "C" int pvs_integrate_lsoda(const double *x0, const double *p, int n_out,
                                   const double *t_out, double rtol, double atol, long max_steps,
                                   double *out, long *stats, int *status) {
    LSODA solver;
    pvs_lsoda_zero_counters(solver);
    solver.jacobian = jacobian;
    solver.coupled = PVS_NX;                    /* the PVS_NQ integrals feed nothing back */
    /* The fast modes that make a loop stiff (velocity loop, observer) last the whole run; LSODA
     * switching back to Adams there ends up with stability-limited Adams steps (measured: 9,000
     * to 17,000 steps instead of 1,700-2,000 on 5% of random scenarios). */
    solver.stay_bdf = true;
    Problem pr{p, 0};
    std::vector<double> y(x0, x0 + N), yout(N + 1);
    int istate = 1, k = 1;
    double t = t_out[0];
    *status = 0;
    for (int i = 0; i < N; ++i) out[i] = x0[i];
    long steps = 0;
    for (; k < n_out; ++k) {
        long left = max_steps - steps;
        if (left <= 0) { *status = -2; break; }
        solver.mxstep = (size_t)left;                    /* LSODA's limit is per output interval */
        solver.lsoda_update(rhs, N, y, yout, &t, t_out[k], &istate, &pr, rtol, atol);
        steps = pvs_lsoda_steps(solver);
        if (istate <= 0) {
            *status = istate == -1 ? -2 : -1;            /* -1: the step limit was reached */
            break;
        }
        int finite = 1;
        for (int i = 0; i < N; ++i) finite &= std::isfinite(yout[i + 1]);
        if (!finite) { *status = -1; break; }
        for (int i = 0; i < N; ++i) y[i] = out[(long)k * N + i] = yout[i + 1];
    }
    stats[0] = steps;
    stats[1] = pr.nfev;
    stats[2] = pvs_lsoda_jacobians(solver);
    stats[3] = pvs_lsoda_method(solver);
    return k;
}
