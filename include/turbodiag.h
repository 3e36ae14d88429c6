/*
 * turbodiag: simulation and diagnosis of the vibration of steam-turbine
 * rotor trains, as one library.  This umbrella header includes every public
 * header, so that a program can start with
 *     #include <turbodiag.h>
 * and build with  cc app.c $(pkg-config --cflags --libs turbodiag).
 * Including only the module headers a program uses (turbodiag/spectrum.h,
 * ...) works as well: each of them is self-contained.
 *
 * The headers are listed by layer (the layers never point back):
 *   core        errors, units, version, number parsing, safe output files,
 *               recordings in and out (used by both wings)
 *   simulation  machine description, finite elements, sparse solver, time
 *               integration, force elements, modes, simulator outputs
 *   diagnosis   recordings, spectra, features, rules, severity, baselines,
 *               trends, orbits, orders, phases, history, reports, pipeline
 * tests/test_headers.c fails when a header of include/turbodiag/ is missing
 * here, and compiles every header on its own in C11 and C++.
 *
 * Every header says who allocates and who frees; every call that can fail
 * takes a caller-owned td_error (turbodiag/error.h).
 */
#ifndef TURBODIAG_H
#define TURBODIAG_H

/* core */
#include <turbodiag/error.h>
#include <turbodiag/io.h>
#include <turbodiag/interrupt.h>
#include <turbodiag/ofile.h>
#include <turbodiag/parse.h>
#include <turbodiag/units.h>
#include <turbodiag/version.h>

/* simulation wing */
#include <turbodiag/coupling.h>
#include <turbodiag/envelope.h>
#include <turbodiag/fe.h>
#include <turbodiag/film.h>
#include <turbodiag/kinematics.h>
#include <turbodiag/machine.h>
#include <turbodiag/modal.h>
#include <turbodiag/newmark.h>
#include <turbodiag/rundir.h>
#include <turbodiag/simout.h>
#include <turbodiag/simrun.h>
#include <turbodiag/simulate.h>
#include <turbodiag/sparse.h>
#include <turbodiag/sweep.h>
#include <turbodiag/unbalance.h>

/* diagnosis wing */
#include <turbodiag/alarm.h>
#include <turbodiag/analysis.h>
#include <turbodiag/baseline.h>
#include <turbodiag/compare.h>
#include <turbodiag/detect.h>
#include <turbodiag/fit.h>
#include <turbodiag/history.h>
#include <turbodiag/orbit.h>
#include <turbodiag/floor.h>
#include <turbodiag/gear.h>
#include <turbodiag/order.h>
#include <turbodiag/tach.h>
#include <turbodiag/phase.h>
#include <turbodiag/pipeline.h>
#include <turbodiag/positions.h>
#include <turbodiag/report.h>
#include <turbodiag/rules.h>
#include <turbodiag/severity.h>
#include <turbodiag/spectrum.h>
#include <turbodiag/walk.h>

#endif
