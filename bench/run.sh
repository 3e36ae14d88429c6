#!/bin/sh
# make bench: speed and memory, measured here and never in the tests.
#  1. diagnose on a 10-minute 51.2 kHz float WAV beside scipy.signal.welch
#     (hann, 65536-point segments, 50 % overlap) reading the same file with
#     python3-soundfile; wall time and peak RSS from /usr/bin/time -v.
#  2. every bench/*.c micro-benchmark built by make (each prints its lines);
#     bench_welch_bare is the streamed spectral stage of diagnose against a
#     bare libsndfile + FFTW Welch loop on the same file, as a ratio; its
#     --programs form compares the whole programs on one CPU (CPU time).
#  3. bench/bench_sweep.sh: 50 K-60 cases of 1.2 s simulated through
#     simulate sweep and GNU parallel -j 2 (skip with TD_BENCH_SWEEP=0).
#  4. bench/bench_watch.sh: recordings per second diagnosed by diagnose
#     watch -j 2, 100 recordings of 10 s at 25.6 kHz (skip with
#     TD_BENCH_WATCH=0).
# bench_history measures PostgreSQL history writes against a scratch
# server (tests/support/pgscratch.sh) started here, when the server
# binaries are installed; without them it measures SQLite only.
set -eu
BUILD=${BUILD:-build}
BIN=${BIN:-bin}
work=${TMPDIR:-/tmp}/turbodiag-bench.$$
mkdir -p "$work"
trap 'sh tests/support/pgscratch.sh stop "$work" 2>/dev/null; rm -rf "$work"' EXIT INT TERM

measure() { # label command...
    label=$1; shift
    /usr/bin/time -v "$@" >"$work/out" 2>"$work/time" || { cat "$work/time"; exit 1; }
    wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$work/time")
    rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$work/time")
    mb=$(awk -v k="$rss" 'BEGIN { printf "%.1f", k / 1024 }')
    printf '%-28s wall %10s   peak RSS %8s MB\n' "$label" "$wall" "$mb"
}

echo "== diagnose vs scipy.signal.welch, 10 min at 51.2 kHz float WAV"
"$BUILD/bench/gen_recording" "$work/rec.wav" 600 51200
ls -l "$work/rec.wav" | awk '{printf "recording: %.1f MB\n", $5 / 1048576}'
# The same segment length as scipy (65536 samples = 0.78125 Hz).
measure "diagnose (resolution 0.78)" "$BIN/diagnose" --speed-rpm 3000 --packets 80 --resolution 0.78125 --json "$work/d.json" "$work/rec.wav"
measure "diagnose (default 1 Hz)" "$BIN/diagnose" --speed-rpm 3000 --packets 80 --json "$work/d1.json" "$work/rec.wav"
measure "scipy.signal.welch" /usr/bin/python3 bench/welch_scipy.py "$work/rec.wav"
cat "$work/out"
/usr/bin/python3 -c "import json; d=json.load(open('$work/d.json')); b=[x for x in d['bands'] if x['name']=='hf'][0]; print('diagnose band 3000-7000 Hz rms_m_s2 = %.6g (segments %d)' % (b['rms_m_s2'], d['spectrum']['averages']))"

echo "== simulate: time runs (wall time from summary.json, steps at dt = 1e-5 s)"
sim_run() { # label ini extra-args...
    label=$1; ini=$2; shift 2
    rm -rf "$work/sim"
    "$BIN/simulate" -o "$work/sim" "$@" "$ini" 2>/dev/null
    /usr/bin/python3 - "$work/sim/summary.json" "$label" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
r, p = d["run"], d["parameters"]
sim_s = p["warmup_s"] + p["duration_s"]
print("%-34s %6d DOF %7d steps  %6.2f us/step  %5.2f s wall per simulated s  %.2f Newton it/step"
      % (sys.argv[2], r["dof"], r["steps"], 1e6 * r["wall_s"] / r["steps"],
         r["wall_s"] / sim_s, r["newton_iterations_per_step"]))
PY
}
sim_run "ROSS reference rotor (3000 rpm)" fixtures/ross-reference-rotor.ini \
    --speed-rpm 3000 --dt-s 1e-5 --duration-s 1 --warmup-s 0 --set simulation.output_rate_hz=51200
sim_run "K-60 train, linear link" fixtures/k60.ini
sim_run "K-60 train, toothed coupling 40 MW" fixtures/k60-twc-healthy-40mw.ini

if TD_BENCH_PG=$(TD_PG_FSYNC=on sh tests/support/pgscratch.sh start "$work"); then
    export TD_BENCH_PG
fi
for b in "$BUILD"/bench/bench_*; do
    [ -x "$b" ] || continue
    echo "== $(basename "$b")"
    "$b"
done

echo "== bench_welch_bare --programs: the whole diagnose program on one CPU against the bare loop"
"$BUILD/bench/bench_welch_bare" --programs "$BIN/diagnose" 600 5

if [ "${TD_BENCH_SWEEP:-1}" != 0 ]; then
    echo "== bench_sweep.sh"
    BIN="$BIN" sh bench/bench_sweep.sh 2
fi

if [ "${TD_BENCH_WATCH:-1}" != 0 ]; then
    echo "== bench_watch.sh"
    BIN="$BIN" BUILD="$BUILD" sh bench/bench_watch.sh 100 2
fi
