/*
 * Unit conversions used at the edges (command lines, files, reports).
 * Inside the library everything is SI.
 */
#ifndef TURBODIAG_UNITS_H
#define TURBODIAG_UNITS_H

/* Standard acceleration of gravity (CGPM 1901), the "g" of accelerometer
 * sensitivities in mV/g. */
#define TD_STANDARD_GRAVITY_M_S2 9.80665

#define TD_SECONDS_PER_MINUTE 60.0

/* Revolutions per minute <-> shaft frequency in hertz. */
static inline double td_rpm_to_hz(double rpm) { return rpm / TD_SECONDS_PER_MINUTE; }
static inline double td_hz_to_rpm(double hz) { return hz * TD_SECONDS_PER_MINUTE; }

/* pi, the one definition in turbodiag (strict C11 <math.h> has no M_PI),
 * and 2 pi for angular frequency. */
#define TD_PI 3.14159265358979323846264338327950288
#define TD_TWO_PI (2.0 * TD_PI)

static inline double td_rpm_to_rad_s(double rpm) { return td_rpm_to_hz(rpm) * TD_TWO_PI; }
static inline double td_rad_s_to_rpm(double w) { return td_hz_to_rpm(w / TD_TWO_PI); }

/* Degrees per radian, for angles in reports and on command lines. */
#define TD_DEG_PER_RAD (360.0 / TD_TWO_PI)

/* Micrometres per metre: shaft positions and orbits are read and reported
 * in um at the edges. */
#define TD_UM_PER_M 1e6

#endif
