#!/bin/sh
# Issue 16 item 3: a sweep of 50 cases of the K-60 toothed family, 1.2 s
# simulated each (0.2 s warm-up + 1.0 s written, the fixture's own), run by
# `simulate sweep` through GNU parallel on both cores; goal under 2 minutes
# wall.  Prints the sweep's wall time, each case's wall time from its
# summary.json, and the ideal figure cases x (wall per case) / jobs, so that
# a faster integrator shows how the sweep scales.
#   sh bench/bench_sweep.sh [JOBS]     (default 2; BIN=bin, TMPDIR=/tmp)
set -eu
BIN=${BIN:-bin}
JOBS=${1:-2}
here=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/turbodiag-sweep.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM

# 10 misalignment offsets x 5 worn-packet counts = 50 cases over the fretted
# 40 MW K-60 (the family diagnose fit searches).
cat >"$work/sweep.ini" <<EOF
[sweep]
machine = $here/fixtures/k60-twc-fretted-40mw.ini
output = $work/sweep
duration_s = 1.0
warmup_s = 0.2

[parameter offset_um]
key = coupling TWC.offset_y_um
range = 0:90:10

[parameter worn_packets]
kind = worn_packets
key = coupling TWC.fretting_packets
range = 0:32:8
EOF

# /usr/bin/time gives the wall time and the CPU time of every process of the
# sweep (simulate sweep, parallel, the shells and each case's simulate): on
# a machine shared with other users the CPU time is the figure that does not
# depend on their load.
/usr/bin/time -f "%e %U %S" -o "$work/time" "$BIN/simulate" sweep -j "$JOBS" "$work/sweep.ini" \
    >"$work/log" 2>&1 || {
    cat "$work/log"
    exit 1
}
/usr/bin/python3 - "$work/sweep" "$work/time" "$JOBS" <<'PY'
import glob, json, os, statistics, sys
d, jobs = sys.argv[1], int(sys.argv[3])
wall, user, system = (float(v) for v in open(sys.argv[2]).read().split()[-3:])
walls, sim = [], []
for f in sorted(glob.glob(os.path.join(d, "case-*", "summary.json"))):
    s = json.load(open(f))
    walls.append(s["run"]["wall_s"])
    sim.append(s["parameters"]["warmup_s"] + s["parameters"]["duration_s"])
n = len(walls)
manifest = sum(1 for _ in open(os.path.join(d, "manifest.jsonl")))
if n != manifest or n != 50:
    sys.exit("bench_sweep: %d cases complete of %d in the manifest (expected 50)" % (n, manifest))
ideal = sum(walls) / jobs
cpu = user + system
print("sweep: %d cases of %.1f s simulated, GNU parallel -j %d: %.1f s wall (goal < 120 s)"
      % (n, sim[0], jobs, wall))
print("  simulate per case: median %.2f s, min %.2f s, max %.2f s wall (%.2f s per simulated s)"
      % (statistics.median(walls), min(walls), max(walls), statistics.median(walls) / sim[0]))
print("  cases x wall per case / %d jobs = %.1f s; sweep overhead (writing, starting, "
      "waiting) %.1f s" % (jobs, ideal, wall - ideal))
print("  CPU time of the whole sweep %.1f s (%.2f s per case); on %d free cores it would take "
      "%.1f s wall" % (cpu, cpu / n, jobs, cpu / jobs))
PY
