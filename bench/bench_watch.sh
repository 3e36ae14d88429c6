#!/bin/sh
# Issue 25: recordings per second diagnosed by `diagnose watch -j JOBS` for
# 10-second 25.6 kHz float WAV recordings (the shape of a plant's periodic
# recordings).  N recordings (each other bytes: gen_recording's SEED) are
# written to a staging folder, the watcher is started on an empty folder
# of the same file system, and once it watches they are renamed in all at
# once; the time runs from the first rename to the N-th JSON line, so it
# holds the events, the locking, hashing and history lookup of each
# recording, its analysis, its history write and its line.  Printed
# beside: one `diagnose` run on one of the recordings (the analysis alone,
# with a process start) and N x that / JOBS, the ideal.
#   sh bench/bench_watch.sh [N] [JOBS]     (default 40 and 2; BIN=bin, BUILD=build)
set -eu
BIN=${BIN:-bin}
BUILD=${BUILD:-build}
N=${1:-40}
JOBS=${2:-2}
work=$(mktemp -d "${TMPDIR:-/tmp}/turbodiag-watch.XXXXXX")
pid=
trap '[ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -rf "$work"' EXIT INT TERM
mkdir "$work/stage" "$work/in"
i=1
while [ "$i" -le "$N" ]; do
    "$BUILD/bench/gen_recording" "$work/stage/rec_$i.wav" 10 25600 "$i"
    i=$((i + 1))
done
ls -l "$work/stage/rec_1.wav" | awk '{printf "recording: 10 s at 25.6 kHz, float WAV, %.2f MB\n", $5 / 1048576}'
opts="--speed-rpm 3000 --packets 80 --units m/s2"
t0=$(date +%s.%N)
"$BIN/diagnose" $opts --json "$work/one.json" "$work/stage/rec_1.wav"
t1=$(date +%s.%N)
"$BIN/diagnose" watch $opts -j "$JOBS" --history "$work/h.db" --jsonl "$work/out.jsonl" \
    "$work/in" 2>"$work/err" &
pid=$!
until grep -q "folder watched" "$work/err" 2>/dev/null; do sleep 0.05; done
t2=$(date +%s.%N)
for f in "$work"/stage/*.wav; do mv "$f" "$work/in/"; done
until [ "$(wc -l <"$work/out.jsonl" 2>/dev/null || echo 0)" -ge "$N" ]; do sleep 0.02; done
t3=$(date +%s.%N)
kill -TERM "$pid"
wait "$pid" || true
pid=
failed=$(grep -c FAILED "$work/err" || true)
awk -v n="$N" -v j="$JOBS" -v one="$(echo "$t1 - $t0" | bc)" -v all="$(echo "$t3 - $t2" | bc)" \
    -v failed="$failed" 'BEGIN {
    printf "one diagnose run:             %6.3f s\n", one
    printf "watch -j %d, %d recordings:   %6.2f s   %.2f recordings/s   (ideal N x one / j: %.2f s)   failed %d\n",
           j, n, all, n / all, n * one / j, failed }'
