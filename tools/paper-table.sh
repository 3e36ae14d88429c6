#!/bin/sh
# The figures of docs/paper-results.md, regenerated: the four K-60 TWC
# fixtures on the paper's linear bearings (eq. 3) and on the nonlinear oil
# films (model = film), each simulated with its defaults (1.2 s, of which
# 1.0 s is written) and bearing 2's vertical acceleration diagnosed with
# diagnose's defaults but the paper's mesh band in Hz (3180-4100 Hz, the
# default follows the speed since issue 12).  Prints one markdown table per
# bearing model.
# About 2.5 minutes on 2 cores.
#
#   tools/paper-table.sh [OUTDIR]      (default out/paper; BIN=bin)
set -eu
out=${1:-out/paper}
bin=${BIN:-bin}
mkdir -p "$out"
# The "-scatter" cases are the fixture with plate-packet gaps scattered by
# 0.5 um (pitch_scatter_m, an ASSUMPTION for manufacturing tolerance): the
# ideal coupling's symmetry forbids a 2X from misalignment, scatter lifts it.
run() { # model case
    d="$out/$1-$2"
    fixture=${2%-scatter}
    scatter=""
    [ "$fixture" != "$2" ] && scatter="coupling TWC.pitch_scatter_m=0.5e-6"
    if [ "$1" = film ]; then
        set -- --set 'bearing B1.model=film' --set 'bearing B2.model=film' \
            --set 'bearing B3.model=film' --set 'bearing B4.model=film'
    else
        set --
    fi
    [ -n "$scatter" ] && set -- "$@" --set "$scatter"
    "$bin/simulate" -o "$d" "$@" "fixtures/k60-twc-$fixture.ini" > "$d.log" 2>&1 ||
        { cat "$d.log" >&2; exit 1; }
    "$bin/diagnose" --band mesh:3180:4100 "$d/B2-vertical.wav" > "$d/b2v.json"
}
for model in linear film; do
    for c in healthy-40mw healthy-53mw fretted-40mw misaligned-40mw \
        healthy-40mw-scatter misaligned-40mw-scatter; do
        run "$model" "$c"
    done
done
python3 tools/paper-table.py "$out"
