/*
 * Experiment 1's closed loop in C, using only the generated controller (pvs_controller.c).
 *
 * Plant: unicycle (1) with the Pioneer 3-DX velocity dynamics (29), integrated by classical
 * Runge-Kutta (RK4) with 1 ms steps; camera: the paper's features (4) of a static cylinder;
 * controller: pvs_step_proof once per control period with the command held in between
 * (zero-order hold), exact (zero) target velocity. Every number (gains, camera, dynamic
 * parameters, initial pose, target) comes from pvs_params.h, written by pvs-verify codegen
 * (default: the paper's Section 5 and experiment 1). Output: CSV on stdout, one row per period.
 *
 * Build and run (see README):
 *   pvs-verify codegen --out build/c
 *   gcc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -Ibuild/c examples/closed_loop.c \
 *       build/c/pvs_controller.c -o build/closed_loop -lm
 *   build/closed_loop [duration_s [period_s]] > exp1.csv
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "pvs_controller.h"
#include "pvs_params.h"

#define WORK 256

/* State s = [x, y, heading, v, omega]; (1) and (29) with the command u = [v_r, omega_r]. */
static void plant(const double s[5], const double u[2], double ds[5]) {
    const double v = s[3], w = s[4];
    ds[0] = v * cos(s[2]);
    ds[1] = v * sin(s[2]);
    ds[2] = w;
    ds[3] = (PVS_THETA[2] / PVS_THETA[0]) * w * w - (PVS_THETA[3] / PVS_THETA[0]) * v + u[0] / PVS_THETA[0];
    ds[4] = -(PVS_THETA[4] / PVS_THETA[1]) * v * w - (PVS_THETA[5] / PVS_THETA[1]) * w + u[1] / PVS_THETA[1];
}

static void rk4(double s[5], const double u[2], double h) {
    double k1[5], k2[5], k3[5], k4[5], tmp[5];
    int i;
    plant(s, u, k1);
    for (i = 0; i < 5; i++) tmp[i] = s[i] + 0.5 * h * k1[i];
    plant(tmp, u, k2);
    for (i = 0; i < 5; i++) tmp[i] = s[i] + 0.5 * h * k2[i];
    plant(tmp, u, k3);
    for (i = 0; i < 5; i++) tmp[i] = s[i] + h * k3[i];
    plant(tmp, u, k4);
    for (i = 0; i < 5; i++) s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* (4): features of the target centre in the camera frame (x to the right, z forward). */
static int features(const double s[5], double xi[2]) {
    const double dx = PVS_TARGET[0] - s[0], dy = PVS_TARGET[1] - s[1];
    const double xc = dx * sin(s[2]) - dy * cos(s[2]);
    const double zc = dx * cos(s[2]) + dy * sin(s[2]);
    if (zc <= 0.0) return 1;
    xi[0] = PVS_CAMERA[0] * xc / zc;
    xi[1] = PVS_CAMERA[0] * PVS_CAMERA[1] / zc;
    return 0;
}

int main(int argc, char **argv) {
    const double duration = argc > 1 ? atof(argv[1]) : 40.0;
    const double period = argc > 2 ? atof(argv[2]) : 0.1;
    const int substeps = (int)(period / 1e-3 + 0.5);
    const int steps = (int)(duration / period + 0.5);
    static double w[WORK];
    const casadi_real *arg[pvs_step_proof_SZ_ARG];
    casadi_real *res[pvs_step_proof_SZ_RES];
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    double s[5] = {PVS_ROBOT_POSE[0], PVS_ROBOT_POSE[1], PVS_ROBOT_POSE[2], 0.0, 0.0};
    double xi[2], v_T[2] = {0.0, 0.0}, mu[2], mu_r[2], mu_ref[2], mu_ref_dot[2], v_xi[2];
    int k, j;

    if (period <= 0.0 || duration <= 0.0 || substeps < 1) {
        fprintf(stderr, "closed_loop: duration and period must be > 0 (period >= 1 ms)\n");
        return 2;
    }
    pvs_step_proof_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    if (sz_w > WORK || sz_iw > 0 || sz_arg > pvs_step_proof_SZ_ARG
        || sz_res > pvs_step_proof_SZ_RES) {
        fprintf(stderr, "closed_loop: work array too small (%ld needed)\n", (long)sz_w);
        return 3;
    }
    arg[0] = xi; arg[1] = PVS_XI_D; arg[2] = v_T; arg[3] = mu; arg[4] = PVS_CAMERA;
    arg[5] = PVS_GAINS; arg[6] = PVS_KC; arg[7] = PVS_THETA; arg[8] = PVS_COMPENSATION;
    res[0] = mu_r; res[1] = mu_ref; res[2] = mu_ref_dot; res[3] = v_xi;

    printf("t,x,y,heading,v,omega,x_m,d_m,v_r,omega_r\n");
    for (k = 0; k <= steps; k++) {
        if (features(s, xi)) {
            fprintf(stderr, "closed_loop: target behind the camera at t = %g s\n", k * period);
            return 1;
        }
        mu[0] = s[3];
        mu[1] = s[4];
        if (pvs_step_proof(arg, res, NULL, w, 0)) return 3;
        printf("%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", k * period,
               s[0], s[1], s[2], s[3], s[4], xi[0], xi[1], mu_r[0], mu_r[1]);
        if (k == steps) break;
        for (j = 0; j < substeps; j++) rk4(s, mu_r, period / substeps);
    }
    return 0;
}
