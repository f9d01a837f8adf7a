/*
 * A scenario's closed loop in C, using only the generated controller (pvs_controller.c) and
 * the scenario's numbers (pvs_params.h), both written by pvs-verify codegen.
 *
 * Plant: unicycle (1) with the Pioneer 3-DX velocity dynamics (29), integrated by classical
 * Runge-Kutta (RK4) with 1 ms steps; camera: the paper's features (4) of the target, which
 * moves as the scenario says (straight line at constant velocity plus a lateral sinusoid);
 * controller: the scenario's (PVS_STEP: pvs_step_proof, pvs_step_printed, pvs_step_repaired
 * or pvs_step_user) once per control period, with the exact target velocity in the camera
 * frame; where the controller's reference prefilter is on (PVS_PREFILTERED 1 in pvs_params.h),
 * the compensation (30) tracking the prefiltered reference mu_f (pvs_prefilter, then
 * pvs_dynamic_compensation) instead of mu_ref; the command held in between (zero-order hold)
 * and saturated at the robot's limits where the scenario asks for them. Output: CSV on
 * stdout, one row per period.
 *
 * Build and run (see README):
 *   pvs-verify codegen --out build/c
 *   gcc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -Ibuild/c build/c/pvs_closed_loop.c \
 *       build/c/pvs_controller.c -o build/closed_loop -lm
 *   build/closed_loop [duration_s [period_s]] > exp1.csv
 *
 * The run ends where the simulator's geometry rule ends it (PVS_VIEW): the target behind the
 * camera, the robot reaching it, or the target outside the image, checked in that order at
 * each period before the row is printed.
 *
 * Exit codes: 0 the run reached its end; 1 the geometry ended it (stderr says how and when);
 * 2 bad arguments; 3 the controller failed or its work array is too small.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "pvs_controller.h"
#include "pvs_params.h"

#define WORK 512

/* Without the reference prefilter (pvs_params.h of a controller without it). */
#ifndef PVS_PREFILTERED
#define PVS_PREFILTERED 0
#endif

/* The blocks read by index below have the lengths of the simulator's parameter layout. */
#if PVS_THETA_LENGTH != 6 || PVS_TARGET_LENGTH != 6 || PVS_CAMERA_LENGTH != 2
#error "pvs_params.h: theta, target and camera blocks of another length than this program reads"
#endif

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

/* Target position and velocity in the world at time t:
 * p(t) = p0 + v t + A n sin(2 pi t / P), n the left normal of v (y where v = 0). */
static void target(double t, double p[2], double dp[2]) {
    const double *m = PVS_TARGET;
    const double speed = sqrt(m[2] * m[2] + m[3] * m[3]);
    const double nx = speed > 0.0 ? -m[3] / speed : 0.0, ny = speed > 0.0 ? m[2] / speed : 1.0;
    const double w = 2.0 * 3.14159265358979323846 / m[5];
    const double a = m[4] * sin(w * t), da = m[4] * w * cos(w * t);
    p[0] = m[0] + m[2] * t + a * nx;
    p[1] = m[1] + m[3] * t + a * ny;
    dp[0] = m[2] + da * nx;
    dp[1] = m[3] + da * ny;
}

/* A world vector in the camera frame of pose s (x to the right, z forward). */
static void to_camera(const double s[5], double dx, double dy, double c[2]) {
    c[0] = dx * sin(s[2]) - dy * cos(s[2]);
    c[1] = dx * cos(s[2]) + dy * sin(s[2]);
}

static int stopped(const char *why, double t) {
    fprintf(stderr, "closed_loop: %s at t = %.6g s\n", why, t);
    return 1;
}

static double clip(double x, double limit) { return x > limit ? limit : (x < -limit ? -limit : x); }

int main(int argc, char **argv) {
    const double duration = argc > 1 ? atof(argv[1]) : 40.0;
    const double period = argc > 2 ? atof(argv[2]) : 0.1;
    const int substeps = (int)(period / 1e-3 + 0.5);
    const int steps = (int)(duration / period + 0.5);
    static double w[WORK];
    const casadi_real *arg[PVS_STEP_SZ_ARG];
    casadi_real *res[PVS_STEP_SZ_RES];
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    double s[5] = {PVS_ROBOT_POSE[0], PVS_ROBOT_POSE[1], PVS_ROBOT_POSE[2],
                   PVS_ROBOT_VELOCITY[0], PVS_ROBOT_VELOCITY[1]};
    double xi[2], v_T[2], mu[2], mu_r[2], mu_ref[2], mu_ref_dot[2], v_xi[2], p[2], dp[2], c[2];
    int k, j;
#if PVS_PREFILTERED
    /* The prefilter's previous mu_f, its new one and rate; the control period it steps by. */
    double mu_f_prev[2], mu_f[2], mu_f_dot[2];
    const double control_period = period;
    const casadi_real *farg[pvs_prefilter_SZ_ARG], *carg[pvs_dynamic_compensation_SZ_ARG];
    casadi_real *fres[pvs_prefilter_SZ_RES], *cres[pvs_dynamic_compensation_SZ_RES];
#endif

    if (period <= 0.0 || duration <= 0.0 || substeps < 1) {
        fprintf(stderr, "closed_loop: duration and period must be > 0 (period >= 1 ms)\n");
        return 2;
    }
    PVS_STEP_WORK(&sz_arg, &sz_res, &sz_iw, &sz_w);
    if (sz_w > WORK || sz_iw > 0 || sz_arg > PVS_STEP_SZ_ARG || sz_res > PVS_STEP_SZ_RES) {
        fprintf(stderr, "closed_loop: work array too small (%ld needed)\n", (long)sz_w);
        return 3;
    }
    arg[0] = xi; arg[1] = PVS_XI_D; arg[2] = v_T; arg[3] = mu; arg[4] = PVS_CAMERA;
    arg[5] = PVS_GAINS; arg[6] = PVS_KC; arg[7] = PVS_THETA; arg[8] = PVS_COMPENSATION;
    res[0] = mu_r; res[1] = mu_ref; res[2] = mu_ref_dot; res[3] = v_xi;
#if PVS_PREFILTERED
    pvs_prefilter_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    if (sz_w > WORK || sz_iw > 0 || sz_arg > pvs_prefilter_SZ_ARG || sz_res > pvs_prefilter_SZ_RES) {
        fprintf(stderr, "closed_loop: work array too small (%ld needed)\n", (long)sz_w);
        return 3;
    }
    pvs_dynamic_compensation_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    if (sz_w > WORK || sz_iw > 0 || sz_arg > pvs_dynamic_compensation_SZ_ARG
        || sz_res > pvs_dynamic_compensation_SZ_RES) {
        fprintf(stderr, "closed_loop: work array too small (%ld needed)\n", (long)sz_w);
        return 3;
    }
    farg[0] = mu_f_prev; farg[1] = mu_ref; farg[2] = mu_ref_dot; farg[3] = PVS_PREFILTER;
    farg[4] = PVS_PREFILTER + 2; farg[5] = &control_period;
    fres[0] = mu_f; fres[1] = mu_f_dot;
    carg[0] = mu; carg[1] = mu_f; carg[2] = mu_f_dot; carg[3] = PVS_THETA;
    carg[4] = PVS_COMPENSATION;
    cres[0] = mu_r;
#endif

    printf("t,x,y,heading,v,omega,x_m,d_m,v_r,omega_r\n");
    for (k = 0; k <= steps; k++) {
        const double t = k * period;
        target(t, p, dp);
        to_camera(s, p[0] - s[0], p[1] - s[1], c);
        if (c[1] <= 0.0) return stopped("target behind the camera", t);
        if (sqrt(c[0] * c[0] + c[1] * c[1]) <= PVS_CAMERA[1] / 2.0 + PVS_VIEW[1])
            return stopped("robot reached the target", t);
        xi[0] = PVS_CAMERA[0] * c[0] / c[1];                  /* (4) */
        xi[1] = PVS_CAMERA[0] * PVS_CAMERA[1] / c[1];
        if (fabs(xi[0]) > PVS_VIEW[0] / 2.0) return stopped("target left the field of view", t);
        to_camera(s, dp[0], dp[1], v_T);
        mu[0] = s[3];
        mu[1] = s[4];
        if (PVS_STEP(arg, res, NULL, w, 0)) return 3;
#if PVS_PREFILTERED
        if (k == 0) {                          /* before the first step: mu, saturated */
            mu_f_prev[0] = clip(mu[0], PVS_PREFILTER[0]);
            mu_f_prev[1] = clip(mu[1], PVS_PREFILTER[1]);
        }
        if (pvs_prefilter(farg, fres, NULL, w, 0)) return 3;
        if (pvs_dynamic_compensation(carg, cres, NULL, w, 0)) return 3;
        mu_f_prev[0] = mu_f[0];
        mu_f_prev[1] = mu_f[1];
#endif
        if (PVS_LIMITS[0] > 0.0) {
            mu_r[0] = clip(mu_r[0], PVS_LIMITS[1]);
            mu_r[1] = clip(mu_r[1], PVS_LIMITS[2]);
        }
        printf("%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t,
               s[0], s[1], s[2], s[3], s[4], xi[0], xi[1], mu_r[0], mu_r[1]);
        if (k == steps) break;
        for (j = 0; j < substeps; j++) rk4(s, mu_r, period / substeps);
    }
    return 0;
}
