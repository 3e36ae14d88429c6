/*
 * The fault detectors of src/detect through the whole pipeline
 * (td_pipeline_run), on synthetic recordings with known answers:
 *   - an outer-race impulse train under a resonance in noise is named
 *     bearing_outer_race at BPFO; the same train buried 30 dB below the
 *     noise, and noise alone, name nothing;
 *   - an inner-race train amplitude-modulated at 1X is named
 *     bearing_inner_race with its sidebands among the lines found;
 *   - no speed: the shaft-order rules and the bearing rules are not
 *     evaluated, each saying why;
 *   - the vibration zone of a tone of known velocity, watch in zone C, and
 *     not evaluated when the recording does not state its unit;
 *   - a gearbox with a tach against its healthy baseline: an eccentric
 *     pinion named gear_eccentricity, a chipped tooth gear_tooth, on the
 *     input shaft; healthy against healthy nothing; without a baseline
 *     the gear rules not evaluated;
 *   - the CWRU rig's inner-race, outer-race and normal records
 *     (fixtures/cwru) named as what they are, and nothing else;
 *   - the table names its detectors.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tdtest.h"
#include "turbodiag/detect.h"
#include "turbodiag/io.h"
#include "turbodiag/kinematics.h"
#include "turbodiag/pipeline.h"
#include "turbodiag/units.h"

#define FS_HZ 12000.0
#define SECONDS 4.0
#define SHAFT_HZ 29.5
/* The CWRU drive-end bearing's published defect orders (SKF 6205). */
#define BPFO 3.5848
#define BPFI 5.4152
#define BSF 2.3570
#define FTF 0.39828
/* The resonance the impacts excite and its damping ratio: a housing mode
 * of a few kHz, as on the CWRU rig (its kurtogram bands lie at 2-6 kHz). */
#define RES_HZ 3000.0
#define RES_ZETA 0.05
#define NOISE_RMS 1.0

typedef enum { NONE, OUTER, INNER } fault;

/* Impacts at the defect rate with 1 % random jitter of each interval (the
 * rolling elements' slip), each ringing the resonance; for the inner race
 * each impact's amplitude follows the load zone, 1 + 0.8 cos(2 pi fr t). */
static void write_bearing(const char *path, fault f, double impact, uint64_t seed)
{
    size_t n = (size_t)(FS_HZ * SECONDS);
    double *x = calloc(n, sizeof *x);
    assert_non_null(x);
    td_test_rng rng = {seed};
    for (size_t i = 0; i < n; i++)
        x[i] = NOISE_RMS * td_test_gauss(&rng);
    if (f != NONE) {
        double rate = (f == OUTER ? BPFO : BPFI) * SHAFT_HZ;
        double wn = 2.0 * TD_PI * RES_HZ;
        size_t ring = (size_t)(8.0 / (RES_ZETA * wn) * FS_HZ); /* 8 time constants */
        for (double t0 = 0.01; t0 < SECONDS; t0 += (1.0 + 0.01 * (2.0 * td_test_uniform(&rng) - 1.0)) / rate) {
            double a = impact;
            if (f == INNER)
                a *= 1.0 + 0.8 * cos(2.0 * TD_PI * SHAFT_HZ * t0);
            size_t i0 = (size_t)ceil(t0 * FS_HZ);
            for (size_t j = 0; j < ring && i0 + j < n; j++) {
                double t = (double)(i0 + j) / FS_HZ - t0;
                x[i0 + j] += a * exp(-RES_ZETA * wn * t) * sin(wn * t);
            }
        }
    }
    td_error err;
    assert_int_equal(td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, FS_HZ, 1, x, n, &err),
                     TD_OK);
    free(x);
}

static void config(td_pipeline_config *cfg, double speed_hz)
{
    td_pipeline_config_init(cfg);
    cfg->analysis.speed_hz = speed_hz;
    cfg->analysis.speed_source = speed_hz > 0.0 ? "option" : NULL;
    td_kin_bearing_orders o = {BPFO, BPFI, BSF, FTF};
    td_error err;
    assert_int_equal(td_kinematics_add_bearing(&cfg->kin, "DE", 0, &o, "test", &err), TD_OK);
    assert_int_equal(td_pipeline_config_finish(cfg, &err), TD_OK);
}

static const td_rules_flag *flag(const td_pipeline_result *r, td_rules_fault f)
{
    return &r->rules.flags[f];
}

static void run(const char *rec, double speed_hz, td_pipeline_result *out)
{
    td_pipeline_config *cfg = malloc(sizeof *cfg);
    assert_non_null(cfg);
    config(cfg, speed_hz);
    td_error err;
    td_status st = td_pipeline_run(cfg, rec, NULL, NULL, out, &err);
    if (st != TD_OK)
        fprintf(stderr, "ERROR: %s\n", err.msg);
    assert_int_equal(st, TD_OK);
    /* The result's report points into the config; the flags do not. */
    free(cfg);
}

static void outer_race_found_at_bpfo(void **state)
{
    (void)state;
    const char *p = td_test_scratch_path("outer.wav");
    /* Impacts of 12 noise r.m.s.: each stands clear of the noise. */
    write_bearing(p, OUTER, 12.0, 1);
    td_pipeline_result r;
    run(p, SHAFT_HZ, &r);
    const td_rules_flag *fo = flag(&r, TD_RULES_BEARING_OUTER_RACE);
    assert_true(fo->applies);
    assert_true(fo->evaluated);
    assert_true(fo->level >= TD_RULES_WATCH);
    assert_non_null(strstr(fo->explanation, "Bearing DE"));
    /* The line named is BPFO within the 2 % slip and a bin. */
    double hz = NAN;
    for (size_t i = 0; i < fo->nevidence; i++)
        if (strcmp(fo->evidence[i].name, "DE BPFO Hz") == 0)
            hz = fo->evidence[i].value;
    assert_true(fabs(hz - BPFO * SHAFT_HZ) <= 0.02 * BPFO * SHAFT_HZ + 2.0);
    /* Nothing else of the bearing. */
    assert_int_equal(flag(&r, TD_RULES_BEARING_INNER_RACE)->level, TD_RULES_OK);
    assert_int_equal(flag(&r, TD_RULES_BEARING_ROLLING_ELEMENT)->level, TD_RULES_OK);
    assert_int_equal(flag(&r, TD_RULES_BEARING_CAGE)->level, TD_RULES_OK);
    td_pipeline_result_free(&r);
}

static void inner_race_found_with_sidebands(void **state)
{
    (void)state;
    const char *p = td_test_scratch_path("inner.wav");
    write_bearing(p, INNER, 12.0, 2);
    td_pipeline_result r;
    run(p, SHAFT_HZ, &r);
    const td_rules_flag *fi = flag(&r, TD_RULES_BEARING_INNER_RACE);
    assert_true(fi->evaluated);
    assert_true(fi->level >= TD_RULES_WATCH);
    double lines = 0.0;
    for (size_t i = 0; i < fi->nevidence; i++)
        if (strcmp(fi->evidence[i].name, "lines found") == 0)
            lines = fi->evidence[i].value;
    /* BPFI, and at least one of its harmonics or 1X sidebands, and with the
     * modulation the sidebands: three lines or more. */
    assert_true(lines >= 3.0);
    assert_int_equal(flag(&r, TD_RULES_BEARING_OUTER_RACE)->level, TD_RULES_OK);
    td_pipeline_result_free(&r);
}

static void buried_or_absent_faults_name_nothing(void **state)
{
    (void)state;
    /* An impact of 0.3 noise r.m.s. rings a mode whose energy per impact
     * is about (0.3)^2 / (4 zeta wn) = 1.2e-5 (noise r.m.s.)^2 s, against
     * the noise's 1 / BPFO_hz = 9.5e-3 per interval: 30 dB below it, under
     * any band the kurtogram may choose. */
    const struct {
        fault f;
        double a;
    } cases[] = {{NONE, 0.0}, {OUTER, 0.3}, {INNER, 0.3}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        for (uint64_t seed = 10; seed < 13; seed++) {
            const char *p = td_test_scratch_path("quiet.wav");
            write_bearing(p, cases[c].f, cases[c].a, seed + 7 * c);
            td_pipeline_result r;
            run(p, SHAFT_HZ, &r);
            for (int f = TD_RULES_BEARING_OUTER_RACE; f <= TD_RULES_BEARING_CAGE; f++) {
                if (flag(&r, (td_rules_fault)f)->level != TD_RULES_OK)
                    fprintf(stderr, "ERROR: case %zu seed %llu: %s\n", c,
                            (unsigned long long)seed, flag(&r, (td_rules_fault)f)->explanation);
                assert_true(flag(&r, (td_rules_fault)f)->evaluated);
                assert_int_equal(flag(&r, (td_rules_fault)f)->level, TD_RULES_OK);
            }
            td_pipeline_result_free(&r);
        }
    }
}

static void without_speed_nothing_is_guessed(void **state)
{
    (void)state;
    const char *p = td_test_scratch_path("nospeed.wav");
    write_bearing(p, OUTER, 12.0, 3);
    td_pipeline_result r;
    run(p, 0.0, &r);
    assert_false(r.current.speed_known);
    assert_string_equal(r.current.speed_source, "none");
    assert_int_equal(r.current.features.orders.nharmonics, 0);
    for (int f = TD_RULES_MISALIGNMENT; f <= TD_RULES_LOOSENESS; f++) {
        assert_false(flag(&r, (td_rules_fault)f)->evaluated);
        assert_non_null(strstr(flag(&r, (td_rules_fault)f)->explanation, "no shaft speed"));
    }
    for (int f = TD_RULES_BEARING_OUTER_RACE; f <= TD_RULES_BEARING_CAGE; f++) {
        assert_false(flag(&r, (td_rules_fault)f)->evaluated);
        assert_non_null(strstr(flag(&r, (td_rules_fault)f)->explanation, "no shaft speed"));
    }
    /* Not evaluated is not ok: only the zone could be judged, and it was
     * not (a WAV states no unit), so the verdict is unknown. */
    assert_int_equal(r.overall, TD_RULES_UNKNOWN);
    td_pipeline_result_free(&r);
}

/* A 160 Hz acceleration tone whose velocity is v_rms (m/s). */
static void write_tone(const char *path, double v_rms)
{
    size_t n = (size_t)(FS_HZ * 2.0);
    double *x = malloc(n * sizeof *x);
    assert_non_null(x);
    double w = 2.0 * TD_PI * 160.0;
    for (size_t i = 0; i < n; i++)
        x[i] = w * v_rms * sqrt(2.0) * sin(w * (double)i / FS_HZ);
    td_error err;
    assert_int_equal(td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, FS_HZ, 1, x, n, &err),
                     TD_OK);
    free(x);
}

static void zone_enters_the_verdict(void **state)
{
    (void)state;
    const char *p = td_test_scratch_path("tone.wav");
    /* ISO 10816-3 group 2, rigid: B/C 2.8 mm/s, C/D 4.5 mm/s. */
    const struct {
        double v;
        td_rules_level want;
    } cases[] = {{1.0e-3, TD_RULES_OK}, {3.5e-3, TD_RULES_WATCH}, {6.0e-3, TD_RULES_ALERT}};
    for (size_t c = 0; c < 3; c++) {
        write_tone(p, cases[c].v);
        td_pipeline_config *cfg = malloc(sizeof *cfg);
        assert_non_null(cfg);
        td_pipeline_config_init(cfg);
        td_error err;
        assert_int_equal(td_severity_config_from_iso(&cfg->severity, "10816-3:group2:rigid", &err),
                         TD_OK);
        assert_int_equal(td_kinematics_set_iso(&cfg->kin, "10816-3:group2:rigid", "test", &err),
                         TD_OK);
        cfg->analysis.unit = "m/s2";
        assert_int_equal(td_pipeline_config_finish(cfg, &err), TD_OK);
        td_pipeline_result r;
        assert_int_equal(td_pipeline_run(cfg, p, NULL, NULL, &r, &err), TD_OK);
        const td_rules_flag *z = flag(&r, TD_RULES_ZONE);
        assert_true(z->evaluated);
        assert_int_equal(z->level, cases[c].want);
        assert_non_null(strstr(z->explanation, "10816-3"));
        /* The worst of all rules: here the zone alone is evaluated. */
        assert_int_equal(r.overall, cases[c].want);
        td_pipeline_result_free(&r);
        /* The same samples with no unit stated: no zone. */
        cfg->analysis.unit = NULL;
        assert_int_equal(td_pipeline_run(cfg, p, NULL, NULL, &r, &err), TD_OK);
        assert_false(flag(&r, TD_RULES_ZONE)->evaluated);
        assert_non_null(strstr(flag(&r, TD_RULES_ZONE)->explanation, "unit"));
        td_pipeline_result_free(&r);
        free(cfg);
    }
}


/* ---- gears ---------------------------------------------------------------
 * A 20-tooth pinion on the input shaft (20 Hz) meshing with a 41-tooth
 * wheel on the output shaft: the mesh at 400 Hz with two harmonics, 10 s
 * (200 input revolutions) at 12.8 kHz, channel 2 a once-per-turn tach.
 * ecc: amplitude modulation of the mesh once per input turn (an eccentric
 * pinion); tooth: a short burst once per input turn (a chipped tooth). */
#define GEAR_FS_HZ 12800.0
#define GEAR_SECONDS 10.0
#define GEAR_FR_HZ 20.0
#define GEAR_Z1 20
/* A hunting-tooth wheel: 41 teeth, so that an event once per input turn
 * is not also synchronous with the output shaft (as it would be at 40). */
#define GEAR_Z2 41

static void write_gearbox(const char *path, double ecc, double tooth, uint64_t seed)
{
    size_t n = (size_t)(GEAR_FS_HZ * GEAR_SECONDS);
    double *x = malloc(2 * n * sizeof *x);
    assert_non_null(x);
    td_test_rng rng = {seed};
    double wm = TD_TWO_PI * GEAR_Z1 * GEAR_FR_HZ, wr = TD_TWO_PI * GEAR_FR_HZ;
    for (size_t i = 0; i < n; i++) {
        double t = (double)i / GEAR_FS_HZ;
        double mod = 1.0 + ecc * cos(wr * t);
        double v = mod * (sin(wm * t) + 0.3 * sin(2.0 * wm * t + 0.4) +
                          0.1 * sin(3.0 * wm * t + 1.1)) +
                   0.3 * td_test_gauss(&rng);
        /* A tooth event at angle 0.3 turn: a 1 ms burst at 3 kHz. */
        double ph = fmod(t * GEAR_FR_HZ, 1.0) - 0.3;
        if (tooth > 0.0 && ph >= 0.0 && ph < 1e-3 * GEAR_FR_HZ)
            v += tooth * sin(TD_TWO_PI * 3000.0 * ph / GEAR_FR_HZ) *
                 exp(-ph / GEAR_FR_HZ / 3e-4);
        x[2 * i] = v;
        /* The tach: high for the first tenth of each turn. */
        x[2 * i + 1] = fmod(t * GEAR_FR_HZ, 1.0) < 0.1 ? 1.0 : 0.0;
    }
    td_error err;
    assert_int_equal(td_io_audio_write_file(path, TD_AUDIO_WAV, TD_AUDIO_FLOAT, GEAR_FS_HZ, 2, x,
                                            n, &err),
                     TD_OK);
    free(x);
}

static td_pipeline_config *gear_config(void)
{
    td_pipeline_config *cfg = malloc(sizeof *cfg);
    assert_non_null(cfg);
    td_pipeline_config_init(cfg);
    td_error err;
    assert_int_equal(td_kinematics_add_shaft(&cfg->kin, "input", 1.0, "test", &err), TD_OK);
    assert_int_equal(td_kinematics_add_shaft(&cfg->kin, "output", (double)GEAR_Z1 / GEAR_Z2, "test",
                                             &err),
                     TD_OK);
    assert_int_equal(td_kinematics_choose_reference(&cfg->kin, "test", &err), TD_OK);
    assert_int_equal(td_kinematics_add_mesh_teeth(&cfg->kin, "mesh", 0, GEAR_Z1, 1, GEAR_Z2,
                                                  "test", &err),
                     TD_OK);
    cfg->analysis.channel = 1;
    cfg->analysis.tach_channel = 2;
    cfg->analysis.pulses_per_rev = 1.0;
    assert_int_equal(td_pipeline_config_finish(cfg, &err), TD_OK);
    return cfg;
}

static void gear_run(const td_pipeline_config *cfg, const char *rec, const char *base,
                     td_pipeline_result *r)
{
    td_error err;
    td_status st = td_pipeline_run(cfg, rec, base, NULL, r, &err);
    if (st != TD_OK)
        fprintf(stderr, "ERROR: %s\n", err.msg);
    assert_int_equal(st, TD_OK);
}

static void gear_faults_against_a_baseline(void **state)
{
    (void)state;
    char base[4096], ecc[4096], chip[4096], same[4096];
    snprintf(base, sizeof base, "%s", td_test_scratch_path("gear-base.wav"));
    snprintf(ecc, sizeof ecc, "%s", td_test_scratch_path("gear-ecc.wav"));
    snprintf(chip, sizeof chip, "%s", td_test_scratch_path("gear-chip.wav"));
    snprintf(same, sizeof same, "%s", td_test_scratch_path("gear-same.wav"));
    write_gearbox(base, 0.02, 0.0, 21);
    write_gearbox(same, 0.02, 0.0, 22);  /* healthy again, other noise */
    write_gearbox(ecc, 0.4, 0.0, 23);    /* sidebands +26 dB           */
    write_gearbox(chip, 0.02, 6.0, 24);  /* a burst of 6 x the mesh    */
    td_pipeline_config *cfg = gear_config();
    td_pipeline_result r;

    /* The tach gives the speed. */
    gear_run(cfg, same, NULL, &r);
    assert_string_equal(r.current.speed_source, "tach");
    td_assert_rel(r.current.speed_hz, GEAR_FR_HZ, 1e-4);
    /* Without a baseline the gear rules are not evaluated, and say why. */
    for (int f = TD_RULES_GEAR_TOOTH; f <= TD_RULES_GEAR_WEAR; f++) {
        assert_true(flag(&r, (td_rules_fault)f)->applies);
        assert_false(flag(&r, (td_rules_fault)f)->evaluated);
        if (strstr(flag(&r, (td_rules_fault)f)->explanation, "baseline") == NULL)
            fprintf(stderr, "ERROR: %s\n", flag(&r, (td_rules_fault)f)->explanation);
        assert_non_null(strstr(flag(&r, (td_rules_fault)f)->explanation, "baseline"));
    }
    td_pipeline_result_free(&r);

    /* Healthy against healthy: nothing. */
    gear_run(cfg, same, base, &r);
    for (int f = TD_RULES_GEAR_TOOTH; f <= TD_RULES_GEAR_WEAR; f++) {
        assert_true(flag(&r, (td_rules_fault)f)->evaluated);
        assert_int_equal(flag(&r, (td_rules_fault)f)->level, TD_RULES_OK);
    }
    td_pipeline_result_free(&r);

    /* The eccentric pinion: gear_eccentricity on the input shaft. */
    gear_run(cfg, ecc, base, &r);
    const td_rules_flag *fe = flag(&r, TD_RULES_GEAR_ECCENTRICITY);
    assert_true(fe->level >= TD_RULES_WATCH);
    assert_non_null(strstr(fe->explanation, "input"));
    assert_int_equal(flag(&r, TD_RULES_GEAR_TOOTH)->level, TD_RULES_OK);
    td_pipeline_result_free(&r);

    /* The chipped tooth: gear_tooth on the input shaft. */
    gear_run(cfg, chip, base, &r);
    const td_rules_flag *ft = flag(&r, TD_RULES_GEAR_TOOTH);
    if (ft->level < TD_RULES_WATCH)
        fprintf(stderr, "ERROR: %s\n", ft->explanation);
    assert_true(ft->level >= TD_RULES_WATCH);
    assert_non_null(strstr(ft->explanation, "input"));
    td_pipeline_result_free(&r);

    /* A burst of 0.02 x the mesh: its energy in the 640-point average is
     * about 1e-3 of the residual noise's (0.3 / sqrt 200 r.m.s.), far below
     * what lifts FM4 and NA4 by their spread: not named. */
    write_gearbox(chip, 0.02, 0.02, 25);
    gear_run(cfg, chip, base, &r);
    assert_true(flag(&r, TD_RULES_GEAR_TOOTH)->evaluated);
    assert_int_equal(flag(&r, TD_RULES_GEAR_TOOTH)->level, TD_RULES_OK);
    td_pipeline_result_free(&r);
    free(cfg);
}

/* ---- real data: the CWRU rig (fixtures/cwru) ----------------------------
 * The drive-end accelerometer with the rig's light machine description:
 * the inner-race record named bearing_inner_race on bearing DE, the
 * outer-race record bearing_outer_race, the normal record nothing, and no
 * shaft, coupling or gear fault on any. */
static void cwru_records_are_named(void **state)
{
    (void)state;
    const char *fx = getenv("TD_FIXTURES_DIR");
    fx = fx != NULL && *fx ? fx : "fixtures";
    const struct {
        const char *file;
        double rpm;
        int fault; /* -1: none */
    } cases[] = {{"cwru_IR007_1hp.wav", 1772, TD_RULES_BEARING_INNER_RACE},
                 {"cwru_OR007at6_1hp.wav", 1773, TD_RULES_BEARING_OUTER_RACE},
                 {"cwru_normal_0hp_tail.wav", 1796, -1}};
    for (size_t c = 0; c < 3; c++) {
        td_pipeline_config *cfg = malloc(sizeof *cfg);
        assert_non_null(cfg);
        td_pipeline_config_init(cfg);
        char ini[4096], rec[4096];
        snprintf(ini, sizeof ini, "%s/cwru-motor.ini", fx);
        snprintf(rec, sizeof rec, "%s/cwru/%s", fx, cases[c].file);
        td_error err;
        assert_int_equal(td_pipeline_config_apply_machine(cfg, ini, &err), TD_OK);
        cfg->analysis.speed_hz = cases[c].rpm / 60.0;
        cfg->analysis.speed_source = "option";
        cfg->analysis.unit = "g";
        cfg->calibration.units = "g";
        assert_int_equal(td_pipeline_config_finish(cfg, &err), TD_OK);
        td_pipeline_result r;
        td_status st = td_pipeline_run(cfg, rec, NULL, NULL, &r, &err);
        if (st != TD_OK)
            fprintf(stderr, "ERROR: %s\n", err.msg);
        assert_int_equal(st, TD_OK);
        for (int f = 0; f < TD_RULES_FAULT_COUNT; f++) {
            const td_rules_flag *fl = flag(&r, (td_rules_fault)f);
            bool want = f == cases[c].fault;
            bool got = fl->applies && fl->level >= TD_RULES_WATCH;
            if (want != got)
                fprintf(stderr, "ERROR: %s: %s %s: %s\n", cases[c].file,
                        td_rules_fault_name((td_rules_fault)f), td_rules_level_name(fl->level),
                        fl->explanation);
            /* A faulty motor may well be in zone C or D; the normal one
             * must not be. */
            if (f != TD_RULES_ZONE || cases[c].fault < 0)
                assert_true(want == got);
        }
        if (cases[c].fault >= 0)
            assert_non_null(strstr(flag(&r, (td_rules_fault)cases[c].fault)->explanation,
                                   "Bearing DE"));
        td_pipeline_result_free(&r);
        free(cfg);
    }
}

static void table_names_its_detectors(void **state)
{
    (void)state;
    assert_int_equal(td_detect_count(), 3);
    assert_string_equal(td_detect_name(0), "bearing");
    assert_string_equal(td_detect_name(1), "gear");
    assert_string_equal(td_detect_name(2), "zone");
    assert_null(td_detect_name(3));
}

/* A finished config moved elsewhere (an array grown by realloc) points at
 * the old place until it is rebound; rebound, every inner pointer is its
 * own again, and a copy's pointers are not its original's. */
static void moved_config_is_rebound(void **state)
{
    (void)state;
    td_pipeline_config *a = malloc(sizeof *a), *b = malloc(sizeof *b);
    assert_non_null(a);
    assert_non_null(b);
    td_pipeline_config_init(a);
    td_error err;
    td_error_clear(&err);
    assert_int_equal(td_pipeline_config_finish(a, &err), TD_OK);
    assert_ptr_equal(a->analysis.hooks, &a->hooks);
    memcpy(b, a, sizeof *b);
    assert_ptr_equal(b->analysis.hooks, &a->hooks); /* the hazard */
    td_pipeline_config_rebind(b);
    assert_ptr_equal(b->analysis.hooks, &b->hooks);
    assert_ptr_equal(b->hooks.arg, &b->detect);
    assert_ptr_equal(b->detect.kin, &b->kin);
    assert_ptr_equal(b->detect.rules, &b->rules);
    assert_ptr_equal(b->detect.severity, &b->severity);
    assert_ptr_equal(a->analysis.hooks, &a->hooks);
    free(a);
    free(b);
}

static const struct CMUnitTest tests[] = {
    cmocka_unit_test(moved_config_is_rebound),
    cmocka_unit_test_setup_teardown(outer_race_found_at_bpfo, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(inner_race_found_with_sidebands, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(buried_or_absent_faults_name_nothing, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(without_speed_nothing_is_guessed, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(zone_enters_the_verdict, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test_setup_teardown(gear_faults_against_a_baseline, td_test_scratch_setup,
                                    td_test_scratch_teardown),
    cmocka_unit_test(cwru_records_are_named),
    cmocka_unit_test(table_names_its_detectors),
};

TD_TEST_MAIN("detect", tests)
