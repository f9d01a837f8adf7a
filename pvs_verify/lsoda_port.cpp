/* The C++ port of ODEPACK's LSODA in lsoda/, compiled once for every closed loop (it does not
 * depend on the system), with the accessors lsoda_driver.cpp needs.
 *
 * The port reports on stderr; in pvs-verify every failure is a status of pvs_integrate_lsoda
 * instead, so its messages go nowhere. Its counters are private members: this translation unit
 * reads them without editing the vendored files (every standard header the port includes is
 * included first, so the macros reach only the port).
 */
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numeric>
#include <vector>

static std::ostream pvs_quiet(nullptr);
#define cerr pvs_quiet
#define fprintf(...) ((void)0)
#define private public
#include "lsoda/LSODA.cpp"
#undef private
#undef fprintf
#undef cerr

#include "lsoda_port.h"

void pvs_lsoda_zero_counters(LSODA &solver) { solver.nst = solver.nje = solver.mused = 0; }
long pvs_lsoda_steps(const LSODA &solver) { return (long)solver.nst; }
long pvs_lsoda_jacobians(const LSODA &solver) { return (long)solver.nje; }
int pvs_lsoda_method(const LSODA &solver) { return (int)solver.mused; }
