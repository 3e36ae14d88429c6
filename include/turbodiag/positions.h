/*
 * Shaft-position trends: the average (DC) positions of the journals in
 * their bearings, read by proximity probes, over weeks and months.
 *
 * Data: td_positions holds readings (time, bearing, x, y in m).  The CSV
 * reader td_positions_read_csv() (src/positions/positions_csv.c) converts the
 * file's micrometres to metres; td_positions_add() builds a set in code.
 * Times are seconds: either as given in the file, or for ISO 8601 dates and
 * datetimes seconds since 1970-01-01T00:00:00Z (a UTC offset in the text is
 * applied; a time without one is taken as UTC).
 *
 * Analysis, per bearing: the change since the baseline reading (the first
 * reading, or the first at or after a chosen date), the least-squares drift
 * in m/s over the readings since then (front ends print um/month with
 * TD_POSITIONS_MONTH_S), the eccentricity |position| / radial clearance.
 * Across a coupling (two bearings, one either side of it; default bearings
 * 2 and 3, the HPR-MLPR coupling of the paper): the common-mode motion of
 * all bearings (the mean displacement vector: thermal growth, oil-film and
 * foundation settling move every journal alike) is removed, and the
 * differential movement of the two coupling bearings is judged against the
 * clearance.
 *
 * Ownership: td_positions_alloc() / td_positions_read_csv() allocate a
 * td_positions, td_positions_free() frees it (NULL-safe).  Results are
 * plain caller-owned structs of fixed size; nothing else is allocated.
 */
#ifndef TURBODIAG_POSITIONS_H
#define TURBODIAG_POSITIONS_H

#include <stdbool.h>
#include <stddef.h>
#include "turbodiag/error.h"
#include "turbodiag/rules.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TD_POSITIONS_NAME_MAX 32   /* bearing name incl. NUL               */
#define TD_POSITIONS_MAX_BEARINGS 32 /* far above any turbine train's count */
#define TD_POSITIONS_MAX_FLAGS (2 + TD_POSITIONS_MAX_BEARINGS)
/* A month for drift rates: 30.44 days (the mean Gregorian month,
 * 365.2425 / 12 = 30.437 days, rounded as maintenance reports do), in s. */
#define TD_POSITIONS_MONTH_S (30.44 * 86400.0)

typedef struct td_positions_reading {
    double t_s;
    size_t bearing;            /* index into td_positions.names            */
    double x_m, y_m;
    size_t line;               /* source line, 0 if added in code          */
} td_positions_reading;

typedef struct td_positions {
    bool time_is_date;         /* times came from ISO 8601 dates           */
    size_t nbearings;
    char names[TD_POSITIONS_MAX_BEARINGS][TD_POSITIONS_NAME_MAX];
    size_t nreadings, cap;
    td_positions_reading *readings; /* size cap, nreadings used            */
} td_positions;

/* An empty set.  NULL on failure. */
td_positions *td_positions_alloc(td_error *err);
void td_positions_free(td_positions *p);

/* Add one reading; the bearing is found by name or added (at most
 * TD_POSITIONS_MAX_BEARINGS).  name_len bytes of name are used.  TD_ERANGE
 * for a time or position that is not finite and for |x_m| or |y_m| beyond
 * TD_POSITIONS_MAX_ABS_M. */
td_status td_positions_add(td_positions *p, double t_s, const char *name, size_t name_len,
                           double x_m, double y_m, size_t line, td_error *err);

/* Largest |time| in seconds accepted as a plain number: 9999-12-31T23:59:59Z
 * in Unix seconds, the last instant a 4-digit ISO 8601 year can name.  A
 * larger number is not a time of a measurement (a misplaced digit, or
 * milli- or microseconds given as seconds). */
#define TD_POSITIONS_MAX_TIME_S 253402300799.0

/* Largest |x| or |y| a shaft-position reading may have: 0.1 m (100000 um).
 * Proximity probes read within their linear range, about 2 mm for the
 * common radial eddy-current probes and some 50 mm for the longest-range
 * ones (differential expansion), and a journal cannot leave its bearing,
 * whose bore radius is of the order of 0.1 m in a 60 MW turbine.  A larger
 * value is a unit mistake (nm or mm written as um) or a damaged file. */
#define TD_POSITIONS_MAX_ABS_M 0.1

/* Parse a time: an ISO 8601 date (2005-01-10), datetime
 * (2005-01-10T08:30, 2005-01-10 08:30:15.5, ...Z, ...+02:00) or a plain
 * decimal number of seconds.  Returns 0 and sets *t_s and *is_date, -1 if
 * it is no time, -2 if it is a number of seconds that is not finite or
 * beyond TD_POSITIONS_MAX_TIME_S. */
int td_positions_parse_time(const char *s, size_t len, double *t_s, bool *is_date);

/* Read a shaft-position CSV (see docs in src/positions/positions_csv.c):
 *   long:  time,bearing,x_um,y_um            one row per reading
 *   wide:  time,B1_x_um,B1_y_um,B2_x_um,...  one row per time
 * Rows whose first field starts with '#' are comments.  Errors name
 * file:line and the column.  Implemented in src/io. */
td_positions *td_positions_read_csv(const char *path, td_error *err);

/* Thresholds and choices; every default and why:
 *  clearance_m = 350e-6: the radial clearance of the paper's "lemon"
 *    bearings (section 5).  Plants set their bearings' value.
 *  coupling_a / coupling_b = "2" / "3": the bearings either side of the
 *    HPR-MLPR coupling in the paper.  A name that is a bare number matches
 *    a bearing whose name ends in that number ("B2", "bearing 2", "2").
 *  coupling_watch_m = 30e-6, coupling_alert_m = 60e-6: the differential
 *    movement of the two coupling bearings is judged against the shaft
 *    alignment tolerances for short flexible couplings at 3000 r/min
 *    (Pruftechnik, ROTALIGN manual, "Suggested shaft alignment
 *    tolerances": offset 0.03 mm "excellent", 0.06 mm "acceptable").  Past
 *    the excellent value the misalignment is large enough to show in the
 *    vibration (watch); past the acceptable one the sliding speed in the
 *    coupling exceeds what lubricated steel on steel tolerates (the table's
 *    basis, 12 mm/s), which is the fretting mechanism of a toothed coupling
 *    (alert).  The journals take up only part of a misalignment of the
 *    axes (the rest bends the shafts and the coupling: the simulated K-60
 *    with 92 um of offset moves its journals 61 um apart), so the journal
 *    differential understates the misalignment and these limits do not
 *    over-alarm.  Other speeds have other tolerances (1500 r/min: 0.06 and
 *    0.09 mm): plants set theirs.
 *  coupling_watch_fraction, coupling_alert_fraction: the same levels as
 *    fractions of the clearance, used only when coupling_watch_m and
 *    coupling_alert_m are 0 (--watch F --alert F); defaults 0.2 and 0.4.
 *  common_watch_fraction = 0.5: when all journals move together by half the
 *    clearance the oil film of every bearing has changed markedly (it is
 *    not misalignment; it is worth a look at loads, oil temperature and
 *    foundation).
 *  absolute_eccentricity = false: probe gap readings have an installation
 *    zero, not the bearing centre (in the paper's Table 1 bearing 4 reads
 *    427 um from zero, more than the 350 um clearance), so |position| /
 *    clearance is reported but not judged unless a plant's probes are
 *    zeroed at the bearing centre; then eccentricity_watch = 0.7 and
 *    eccentricity_alert = 0.9 of the clearance (a journal running at 90 %
 *    of the clearance has little oil film left).
 *  use_since / since_t_s: baseline at the first reading at or after this
 *    time instead of the first reading.
 * Every level is reached at its threshold ("watch from 0.2"), with a
 * relative allowance of 1e-9 for the round-off of the unit conversion and
 * the differences (70 um / 350 um computes as 0.19999999999999998). */
typedef struct td_positions_config {
    double clearance_m;
    char coupling_a[TD_POSITIONS_NAME_MAX];
    char coupling_b[TD_POSITIONS_NAME_MAX];
    double coupling_watch_m;           /* 0: coupling_watch_fraction x clearance */
    double coupling_alert_m;
    double coupling_watch_fraction;
    double coupling_alert_fraction;
    double common_watch_fraction;
    bool absolute_eccentricity;
    double eccentricity_watch;
    double eccentricity_alert;
    bool use_since;
    double since_t_s;
} td_positions_config;

typedef struct td_positions_bearing {
    char name[TD_POSITIONS_NAME_MAX];
    size_t nused;              /* readings at or after the baseline         */
    double t0_s, t1_s;         /* baseline and latest reading times        */
    double x0_m, y0_m;         /* baseline position                        */
    double x1_m, y1_m;         /* latest position                          */
    double dx_m, dy_m, moved_m;        /* change since the baseline        */
    double res_dx_m, res_dy_m, res_m;  /* change less the common mode      */
    bool have_drift;           /* >= 2 readings at distinct times          */
    double drift_x_m_s, drift_y_m_s, drift_m_s; /* least-squares slopes    */
    double eccentricity;       /* |latest position| / clearance            */
    bool beyond_clearance;     /* absolute mode: eccentricity > 1, which no
                                  journal reaches: a probe reference fault  */
} td_positions_bearing;

typedef struct td_positions_flag {
    char what[TD_RULES_NAME_MAX];      /* "misalignment", "common movement",
                                          "eccentricity"                   */
    td_rules_level level;
    size_t nevidence;
    td_rules_evidence evidence[TD_RULES_MAX_EVIDENCE];
    char explanation[TD_RULES_EXPLANATION_MAX];
} td_positions_flag;

typedef struct td_positions_result {
    size_t nbearings;
    td_positions_bearing bearings[TD_POSITIONS_MAX_BEARINGS];
    double common_dx_m, common_dy_m, common_m;
    bool have_coupling;
    size_t coupling_a, coupling_b;     /* indices into bearings            */
    double coupling_dx_m, coupling_dy_m, coupling_m, coupling_fraction;
    double coupling_drift_m_s;         /* differential drift rate, 0 if n/a */
    size_t nflags;
    td_positions_flag flags[TD_POSITIONS_MAX_FLAGS]; /* [0] misalignment   */
} td_positions_result;

void td_positions_config_default(td_positions_config *cfg);
/* The misalignment levels in metres: the absolute values when set, else the
 * fractions times the clearance. */
double td_positions_coupling_watch_m(const td_positions_config *cfg);
double td_positions_coupling_alert_m(const td_positions_config *cfg);
td_status td_positions_config_check(const td_positions_config *cfg, td_error *err);

/* Analyse a set.  TD_ESHORT if the set is empty or a bearing has no
 * reading at or after since_t_s; TD_EINVAL if a coupling bearing is not in
 * the data (the message lists the bearings there are). */
td_status td_positions_analyze(const td_positions_config *cfg, const td_positions *data,
                               td_positions_result *out, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
