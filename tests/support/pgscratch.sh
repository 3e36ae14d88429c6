#!/bin/sh
# A throw-away PostgreSQL server for the tests and benchmarks of the
# PostgreSQL history, in a folder of their own:
#
#   sh tests/support/pgscratch.sh start DIR   prints a connection URI
#   sh tests/support/pgscratch.sh stop DIR    stops the server
#
# The cluster (initdb, trust authentication, superuser "td", database
# "postgres") lives in DIR/pg and listens only on a unix socket in DIR/pg
# (listen_addresses empty: no port is taken, nothing outside the machine
# can reach it).  PostgreSQL refuses to run as root, as CI runs: as root
# the server runs as the unprivileged user nobody (setpriv), DIR/pg made
# its.  The binaries are found by pg_config --bindir, then in
# /usr/lib/postgresql/*/bin (Debian puts them there, off PATH).
#
# Exit status: 0 started (or stopped); 77 when no PostgreSQL server
# binaries are installed (the caller skips with the line printed on
# stderr); 1 when the server would not start (its log on stderr).
set -eu
cmd=${1:?usage: pgscratch.sh start|stop DIR}
dir=${2:?usage: pgscratch.sh start|stop DIR}

bindir=""
if command -v pg_config >/dev/null 2>&1; then
    b=$(pg_config --bindir 2>/dev/null || true)
    [ -x "$b/initdb" ] && [ -x "$b/pg_ctl" ] && bindir=$b
fi
if [ -z "$bindir" ]; then
    for b in $(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -t/ -k4 -n -r); do
        if [ -x "$b/initdb" ] && [ -x "$b/pg_ctl" ]; then bindir=$b; break; fi
    done
fi
if [ -z "$bindir" ]; then
    echo "skipped: no PostgreSQL server (initdb, pg_ctl) installed; Debian: apt-get install postgresql" >&2
    exit 77
fi

# As root, run the server's programs as nobody; otherwise as ourselves.
as_server() {
    if [ "$(id -u)" = 0 ]; then
        setpriv --reuid=nobody --regid=nogroup --clear-groups -- "$@"
    else
        "$@"
    fi
}

pg=$dir/pg
case $cmd in
start)
    mkdir -p "$pg"
    if [ "$(id -u)" = 0 ]; then
        # nobody must reach DIR/pg through DIR (search permission only).
        chmod o+x "$dir"
        chown nobody:nogroup "$pg"
    fi
    as_server "$bindir/initdb" -D "$pg/data" -A trust -U td -E UTF8 --locale=C.UTF-8 \
        --no-sync >"$pg/initdb.log" 2>&1 || { cat "$pg/initdb.log" >&2; exit 1; }
    # fsync off unless TD_PG_FSYNC=on (the benchmark's): a scratch server
    # that a crash may lose whole.
    as_server "$bindir/pg_ctl" -D "$pg/data" -l "$pg/log" -w -t 60 \
        -o "-k $pg -c listen_addresses= -c fsync=${TD_PG_FSYNC:-off} -c max_connections=60" start \
        >/dev/null 2>&1 || { cat "$pg/log" >&2; exit 1; }
    # The socket folder as a percent-encoded host in the URI.
    host=$(printf '%s' "$pg" | sed 's|%|%25|g; s|/|%2F|g; s| |%20|g')
    echo "postgresql://td@$host/postgres"
    ;;
stop)
    [ -d "$pg/data" ] || exit 0
    as_server "$bindir/pg_ctl" -D "$pg/data" -m immediate -w stop >/dev/null 2>&1 || true
    ;;
*)
    echo "usage: pgscratch.sh start|stop DIR" >&2
    exit 2
    ;;
esac
