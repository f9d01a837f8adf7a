/* Counters of an LSODA solver (lsoda_port.cpp): steps taken, Jacobian evaluations, and the
 * method of the last step (1 Adams, 2 BDF); the port's constructor leaves them unset, and a
 * first call that fails on its input checks would too: zero them first. */
#ifndef PVS_LSODA_PORT_H
#define PVS_LSODA_PORT_H
#include "lsoda/LSODA.h"

void pvs_lsoda_zero_counters(LSODA &solver);
long pvs_lsoda_steps(const LSODA &solver);
long pvs_lsoda_jacobians(const LSODA &solver);
int pvs_lsoda_method(const LSODA &solver);
#endif
