/*
 * Phase of the shaft orders (1X, 2X, ...) across the channels of one
 * synchronous recording, the measurement behind the phase rules of
 * misalignment (1X near 180 degrees apart across a coupling) and unbalance
 * (1X in phase, the pattern of the mode).
 *
 *  - Relative phase, from the Welch cross-spectrum (td_spectrum_welch_cross,
 *    src/spectrum): the lag of every channel behind the reference channel
 *    (channel 0) at each order line, with the magnitude-squared coherence
 *    at that line and the random error of the phase from Bendat & Piersol.
 *  - Absolute phase, when a keyphasor channel is given: its pulses
 *    (td_order_pulses, turbodiag/order.h) give the measured shaft speed and
 *    the shaft angle; each revolution's order vector (td_order_track) is
 *    averaged over all revolutions (synchronous, vector averaging).
 *
 * Phase convention (that of turbodiag/order.h and `diagnose bode`, and of
 * Bently Nevada's Bode and polar plots): the phase LAG, in degrees, the
 * angle the shaft turns from the keyphasor pulse to the positive peak of
 * the order-k signal (times k): a signal A cos(k theta - phi) has phase phi.
 * Absolute phases lie in [0, 360).  A relative phase is the lag of the
 * channel behind the reference, phi_j - phi_ref, wrapped to (-180, 180].
 *
 * When a phase means something (docs/diagnose.md "Phase"): a line must stand
 * line_margin_db (TD_ANALYSIS_LINE_MARGIN_DB, 10 dB, as every order line of
 * the analysis) above its noise floor in the channel (and in the reference
 * for a relative phase), the coherence with the reference at the line must
 * reach min_coherence (TD_PHASE_MIN_COHERENCE = 0.9) over at least
 * TD_PHASE_MIN_AVERAGES independent segments.  Otherwise the phase is NAN
 * and `valid` false, with the reason in `why`.
 *
 * Ownership: plain caller-owned structs; nothing is allocated that the
 * caller must free.  td_phase_run_files holds each channel whole in memory
 * while tracking the keyphasor (like td_order_bode); the cross-spectrum
 * itself streams.
 */
#ifndef TURBODIAG_PHASE_H
#define TURBODIAG_PHASE_H

#include <stdbool.h>
#include <stddef.h>
#include "turbodiag/error.h"
#include "turbodiag/order.h"
#include "turbodiag/spectrum.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TD_PHASE_MAX_CHANNELS 16
#define TD_PHASE_MAX_ORDERS 4     /* orders 1..TD_PHASE_MAX_ORDER each once   */
#define TD_PHASE_MAX_ORDER 10
/* gamma^2 >= 0.9 over n_d >= 8 independent averages bounds the random error
 * of the phase, sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d)) (Bendat & Piersol,
 * Random Data, 4th ed., eq. 9.52), to 4.8 degrees (one sigma), small beside
 * the 180 degrees that separate the misalignment and unbalance patterns. */
#define TD_PHASE_MIN_COHERENCE 0.9
#define TD_PHASE_MIN_AVERAGES 8
/* Revolutions the keyphasor must cover for an absolute phase. */
#define TD_PHASE_MIN_REVOLUTIONS 8

typedef struct td_phase_config {
    double shaft_hz;            /* nominal shaft frequency; > 0 unless a
                                   keyphasor gives it                         */
    double speed_search;        /* fraction around shaft_hz where the 1X line
                                   of the reference is looked for (default
                                   0.1); 0 keeps shaft_hz                     */
    size_t norders;
    int orders[TD_PHASE_MAX_ORDERS]; /* default {1, 2}                       */
    double resolution_hz;       /* Welch resolution, default 0.5 Hz            */
    double overlap;             /* default 0.5                                */
    td_spectrum_window window;  /* default hann                               */
    double min_coherence;       /* default TD_PHASE_MIN_COHERENCE             */
    double line_margin_db;      /* default TD_ANALYSIS_LINE_MARGIN_DB         */
    td_order_pulse_config pulse;/* keyphasor edges                            */
    int pulses_per_rev;         /* keyphasor pulses per revolution, >= 1      */
    double rate_hz;             /* files: rate of CSV without time, 0: file's */
} td_phase_config;

void td_phase_config_init(td_phase_config *cfg);

/* Parse "1,2" (orders 1..TD_PHASE_MAX_ORDER, distinct, at most
 * TD_PHASE_MAX_ORDERS) into cfg.  TD_EINVAL naming the text otherwise. */
td_status td_phase_config_parse_orders(td_phase_config *cfg, const char *text, td_error *err);

typedef enum td_phase_speed_source {
    TD_PHASE_SPEED_NOMINAL = 0,   /* cfg.shaft_hz as given                  */
    TD_PHASE_SPEED_SPECTRUM,      /* 1X line of the reference channel       */
    TD_PHASE_SPEED_KEYPHASOR      /* measured from the pulses               */
} td_phase_speed_source;

/* "nominal", "spectrum", "keyphasor". */
const char *td_phase_speed_source_name(td_phase_speed_source s);

/* One channel at one order. */
typedef struct td_phase_line {
    int order;
    double freq_hz;               /* order x shaft_hz                       */
    double amplitude_rms;         /* r.m.s. of the line (signal's unit): the
                                     PSD integrated over the window's main
                                     lobe                                   */
    double floor_rms;             /* r.m.s. noise in one line there         */
    double snr_db;                /* line bin over the floor, dB            */
    bool present;                 /* snr_db >= line_margin_db               */
    /* Against the reference channel (0), from the cross-spectrum. */
    double rel_phase_deg;         /* lag behind the reference, (-180, 180]  */
    double coherence;             /* gamma^2 at the line                    */
    double rel_phase_std_deg;     /* Bendat & Piersol random error, 1 sigma */
    bool rel_valid;
    char rel_why[96];             /* "" when valid                          */
    /* Against the keyphasor (orders 1 and 2 only). */
    double kp_phase_deg;          /* lag after the pulse, [0, 360); NAN     */
    double kp_amplitude_rms;      /* |vector average| / sqrt 2; NAN         */
    double kp_consistency;        /* |mean vector| / mean |vector|, [0, 1]  */
    bool kp_valid;
    char kp_why[96];
} td_phase_line;

typedef struct td_phase_result {
    double sample_rate_hz;
    size_t samples;               /* frames per channel                     */
    double resolution_hz;
    size_t averages, independent_segments;
    double shaft_hz;
    td_phase_speed_source speed_source;
    bool have_keyphasor;
    size_t npulses, revolutions;
    int pulses_per_rev;
    size_t nchannels, norders;
    int orders[TD_PHASE_MAX_ORDERS];
    td_phase_line lines[TD_PHASE_MAX_CHANNELS][TD_PHASE_MAX_ORDERS];
} td_phase_result;

/* Measure on arrays: x[c] (c < nchannels, 2 .. TD_PHASE_MAX_CHANNELS; one
 * channel is accepted for the keyphasor phase alone) of n samples each at
 * rate_hz, sampled together; kp (n samples, NULL without keyphasor) the
 * keyphasor channel of the same clock.  Errors: TD_EINVAL (config, no
 * speed), TD_ESHORT (shorter than one segment, fewer than 4 pulses),
 * TD_EFORMAT (a keyphasor without pulses). */
td_status td_phase_run(const td_phase_config *cfg, const double *const *x, size_t nchannels,
                       size_t n, double rate_hz, const double *kp, td_phase_result *out,
                       td_error *err);

/* The same on files: paths[c] channel channels[c] (1-based) through
 * turbodiag/io.h, kp_path / kp_channel (NULL for none).  Every channel must
 * have the same sample rate and length (errors name the file). */
td_status td_phase_run_files(const td_phase_config *cfg, const char *const *paths,
                             const int *channels, size_t nchannels, const char *kp_path,
                             int kp_channel, td_phase_result *out, td_error *err);

#ifdef __cplusplus
}
#endif
#endif
