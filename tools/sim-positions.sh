#!/bin/sh
# Writes, on standard output, the shaft-position CSV that `diagnose
# positions` reads (long form: time,bearing,x_um,y_um) from two runs of
# bin/simulate: the mean journal positions of every bearing (bearings.csv:
# mean_y_m horizontal, mean_z_m vertical, the journal relative to its
# pedestal as a proximity probe sees it) of BASELINE_DIR as the reading at
# t = 0 s and of CASE_DIR as the reading at t = 1 s.  `diagnose positions
# --machine MACHINE.ini` then judges the differential movement across the
# coupling, as it would two probe readings taken months apart.
#
# usage: tools/sim-positions.sh BASELINE_DIR CASE_DIR > positions.csv
# Exit 3 when a bearings.csv is missing, 4 when one is malformed or the two
# runs do not list the same bearings.
set -u
if [ $# -ne 2 ]; then
    echo "usage: sim-positions.sh BASELINE_DIR CASE_DIR" >&2
    exit 1
fi
for d in "$1" "$2"; do
    if [ ! -r "$d/bearings.csv" ]; then
        echo "sim-positions: $d/bearings.csv: cannot be read (give simulate -o folders)" >&2
        exit 3
    fi
done
awk -F, '
    FNR == 1 {
        file++
        if ($1 != "bearing" || $4 != "mean_y_m" || $5 != "mean_z_m") {
            printf "sim-positions: %s:1: expected the header bearing,...,mean_y_m,mean_z_m\n",
                   FILENAME > "/dev/stderr"
            bad = 1
            exit 4
        }
        if (file == 1)
            print "time,bearing,x_um,y_um"
        next
    }
    {
        if (NF < 5 || $4 !~ /^[-+0-9.eE]+$/ || $5 !~ /^[-+0-9.eE]+$/) {
            printf "sim-positions: %s:%d: expected a bearing row with numbers\n", FILENAME, FNR \
                > "/dev/stderr"
            bad = 1
            exit 4
        }
        seen[file, $1] = 1
        names[$1] = 1
        printf "%d,%s,%.6f,%.6f\n", file - 1, $1, $4 * 1e6, $5 * 1e6
    }
    END {
        if (bad)
            exit 4
        for (n in names)
            if (!seen[1, n] || !seen[2, n]) {
                printf "sim-positions: bearing %s is not in both runs\n", n > "/dev/stderr"
                exit 4
            }
    }' "$1/bearings.csv" "$2/bearings.csv"
