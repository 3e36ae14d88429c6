#!/bin/sh
# The layering check (docs/architecture.md): every #include in the library
# (src/*/, include/turbodiag/) and the programs (simulate/, diagnose/) is
# checked against the layer table, tools/layers.txt:
#
#   sh tools/check_layers.sh [--objects BUILD] [ROOT [TABLE]]
#
# With --objects, the compiled objects under BUILD (BUILD/src/*/*.o,
# BUILD/simulate/*.o, BUILD/diagnose/*.o) are checked too, by the same
# rules, for the td_ functions and data each uses from another folder
# (nm): a header declaring a function that a higher layer defines would
# pass the include check but not this one.
#
# ROOT is the top of the tree (default: the folder above this script),
# TABLE the layer table (default ROOT/tools/layers.txt).  A file may
# include a header of its own layer or of a lower rank; a header of a
# higher rank, or of the other wing (simulation <-> diagnosis), is a
# forbidden include, reported as
#   src/simulate/job.c:16: forbidden include "turbodiag/report.h": layer simulation (src/simulate) may not include diagnosis (src/report), of the other wing
# Exit status: 0 when every include (and use) is allowed, 1 when any is
# forbidden or unknown (a header or folder the table does not list), 2 when
# the table, the tree or the objects cannot be read.
set -u
objects=
if [ "${1:-}" = --objects ]; then
    objects=${2:?check_layers: --objects needs a build folder}
    shift 2
    case $objects in /*) ;; *) objects=$(pwd)/$objects ;; esac
fi
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "${1:-$here/..}" && pwd) || exit 2
table=${2:-$root/tools/layers.txt}
case $table in /*) ;; *) table=$(pwd)/$table ;; esac
if [ ! -r "$table" ]; then
    echo "check_layers: cannot read the layer table $table" >&2
    exit 2
fi
if [ ! -d "$root/src" ]; then
    echo "check_layers: $root has no src/ folder" >&2
    exit 2
fi
cd "$root" || exit 2

# The files checked, one per line, relative to ROOT.  Sub-folders of a
# module (src/report/assets/node_modules) hold no C and are not looked at.
files=$(ls src/*/*.c src/*/*.h include/turbodiag/*.h simulate/*.c simulate/*.h \
           diagnose/*.c diagnose/*.h 2>/dev/null)
[ -n "$files" ] || { echo "check_layers: no sources under $root" >&2; exit 2; }

# The files that exist, so that a bare "x.h" can be found beside its includer.
existing=$files

awklib='
function fail_table(msg) {
    printf "%s:%d: %s\n", table, tline, msg > "/dev/stderr"
    bad_table = 1
}
BEGIN {
    tline = 0
    while ((getline line < table) > 0) {
        tline++
        sub(/#.*/, "", line)
        n = split(line, w, " ")
        if (n == 0)
            continue
        if (w[1] == "layer" && n == 4) {
            if (w[3] !~ /^[0-9]+$/) { fail_table("rank must be a number: " w[3]); continue }
            rank[w[2]] = w[3] + 0; wing[w[2]] = w[4]
        } else if (w[1] == "folder" && n == 3) {
            if (!(w[3] in rank)) { fail_table("folder " w[2] " in unknown layer " w[3]); continue }
            layer[w[2]] = w[3]
        } else if (w[1] == "header" && n == 3) {
            hfolder[w[2]] = w[3]
        } else if (w[1] == "generated" && n == 3) {
            generated[w[3] "/" w[2]] = 1
        } else
            fail_table("expected \"layer NAME RANK WING\", \"folder PATH LAYER\", " \
                       "\"header NAME FOLDER\" or \"generated NAME FOLDER\"")
    }
    close(table)
    for (h in hfolder)
        if (!(hfolder[h] in layer))
            fail_table("header " h " in unlisted folder " hfolder[h])
    if (bad_table)
        exit 2
}
# Why layer from may not use layer to ("" when it may).
function forbidden(from, to) {
    if (to == from)
        return ""
    if (wing[to] != "-" && wing[from] != "-" && wing[to] != wing[from])
        return "of the other wing"
    if (rank[to] >= rank[from])
        return sprintf("a higher layer (rank %d >= %d)", rank[to], rank[from])
    return ""
}
'

awk -v table="$table" -v existing="$existing" "$awklib"'
BEGIN {
    ne = split(existing, ex, "\n")
    for (i = 1; i <= ne; i++)
        present[ex[i]] = 1
}
# The folder that owns the file at path (its layer is the folder'\''s).
function folder_of(path,    d) {
    if (path ~ /^include\/turbodiag\//)
        return header_folder(substr(path, 19))
    d = path
    sub(/\/[^\/]*$/, "", d)
    return d
}
function header_folder(name,    base) {
    if (name in hfolder)
        return hfolder[name]
    base = name
    sub(/\.h$/, "", base)
    if (("src/" base) in layer)
        return "src/" base
    return ""
}
function report(msg) {
    printf "%s:%d: %s\n", FILENAME, FNR, msg
    nbad++
}
FNR == 1 {
    me = folder_of(FILENAME)
    if (me == "" || !(me in layer)) {
        if (FILENAME ~ /^include\//)
            printf "%s:1: header not in the layer table %s (add a \"header\" line)\n", FILENAME, table
        else
            printf "%s:1: folder %s not in the layer table %s (add a \"folder\" line)\n",
                FILENAME, me, table
        nbad++
        nextfile
    }
    mylayer = layer[me]
}
/^[ \t]*#[ \t]*include[ \t]*["<]/ {
    line = $0
    sub(/^[ \t]*#[ \t]*include[ \t]*/, "", line)
    q = substr(line, 1, 1)
    inc = substr(line, 2)
    if (q == "\"")
        sub(/".*/, "", inc)
    else
        sub(/>.*/, "", inc)
    if (inc ~ /^turbodiag\//) {
        target = header_folder(substr(inc, 11))
        if (target == "") {
            report("include \"" inc "\": header not in the layer table " table)
            next
        }
    } else if (q == "<")
        next                       # a system or outside library header
    else if (inc !~ /\//) {
        # A bare name: the folder'\''s own private header, or one the build
        # generates for it.
        dir = FILENAME
        sub(/\/[^\/]*$/, "", dir)
        if ((dir "/" inc) in present || (me "/" inc) in generated)
            next
        report("include \"" inc "\": no such header in " dir "/ and not a generated one")
        next
    } else {
        # "module/private.h": the private header of src/module.
        target = inc
        sub(/\/[^\/]*$/, "", target)
        target = "src/" target
        if (!(target in layer)) {
            report("include \"" inc "\": folder " target " not in the layer table " table)
            next
        }
    }
    tl = layer[target]
    why = forbidden(mylayer, tl)
    if (why != "")
        report(sprintf("forbidden include \"%s\": layer %s (%s) may not include %s (%s), %s",
                       inc, mylayer, me, tl, target, why))
}
END {
    if (bad_table)
        exit 2
    if (nbad) {
        printf "check_layers: %d forbidden or unknown include(s); layers: %s\n", nbad, table
        exit 1
    }
}
' $files
status=$?
[ -n "$objects" ] || exit $status
[ $status -le 1 ] || exit $status

# The objects: "D symbol folder" for what each defines, "U symbol folder
# object" for what it uses, then the same rules over the uses.
# Only objects whose source still exists (in the tree, or beside the object)
# count: a build folder keeps the objects of files since moved or removed.
objs=$(cd "$objects" 2>/dev/null && for o in src/*/*.o simulate/*.o diagnose/*.o; do
    [ -f "$o" ] || continue
    if [ -f "$root/${o%.o}.c" ] || [ -f "${o%.o}.c" ]; then echo "$o"; fi
done)
if [ -z "$objs" ]; then
    echo "check_layers: no objects under $objects (build first)" >&2
    exit 2
fi
( cd "$objects" && for o in $objs; do
    d=${o%/*}
    nm "$o" | awk -v d="$d" '$2 ~ /^[TDRBC]$/ && $3 ~ /^td_/ { print "D", $3, d }'
    nm -u "$o" | awk -v d="$d" -v o="$o" '$2 ~ /^td_/ { print "U", $2, d, o }'
done ) | awk -v table="$table" -v objects="$objects" "$awklib"'
$1 == "D" { def[$2] = $3; next }
$1 == "U" { nuse++; usym[nuse] = $2; udir[nuse] = $3; uobj[nuse] = $4 }
END {
    for (i = 1; i <= nuse; i++) {
        s = usym[i]; from = udir[i]
        if (!(s in def) || def[s] == from)
            continue               # defined outside the library, or here
        if (!(from in layer) || !(def[s] in layer)) {
            printf "%s/%s: uses %s of %s: folder not in the layer table %s\n",
                objects, uobj[i], s, def[s], table
            nbad++
            continue
        }
        why = forbidden(layer[from], layer[def[s]])
        if (why != "") {
            printf "%s/%s: forbidden use of %s: layer %s (%s) may not use %s (%s), %s\n",
                objects, uobj[i], s, layer[from], from, layer[def[s]], def[s], why
            nbad++
        }
    }
    if (nbad) {
        printf "check_layers: %d forbidden use(s) in the objects; layers: %s\n", nbad, table
        exit 1
    }
}'
status2=$?
[ $status2 -gt $status ] && status=$status2
exit $status
