/* Nanoseconds per call of the generated controller step (kinematic law + dynamic compensation).
 * Inputs vary every call (no constant folding); the result is accumulated so the loop is kept.
 * Usage: bench_step [calls] */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "pvs_controller.h"

int main(int argc, char **argv) {
    const long n = argc > 1 ? atol(argv[1]) : 2000000L;
    static double w[256];
    double xi[2] = {-100.0, 200.0}, xi_d[2] = {0.0, 270.0}, v_T[2] = {0.05, 0.1};
    double mu[2] = {0.1, 0.05}, camera[2] = {850.0, 0.2};
    double gains[8] = {0.25, 15.0, 70.0, 100.0, 20.0, 30.0, 30.0, 20.0}, Kc[2] = {70.0, 4.0};
    double theta[6] = {0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768};
    double comp[4] = {0.01, 0.05, 0.03, 0.12};
    double mu_r[2], mu_ref[2], mu_ref_dot[2], v_xi[2], acc = 0.0;
    const casadi_real *arg[9] = {xi, xi_d, v_T, mu, camera, gains, Kc, theta, comp};
    casadi_real *res[4] = {mu_r, mu_ref, mu_ref_dot, v_xi};
    struct timespec a, b;
    long i;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (i = 0; i < n; i++) {
        xi[0] = -100.0 + 1e-6 * (double)(i & 1023);
        pvs_step_proof(arg, res, NULL, w, 0);
        acc += mu_r[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.2f ns/call (%ld calls, checksum %.6g)\n",
           ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / (double)n,
           n, acc);
    return 0;
}
