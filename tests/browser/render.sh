#!/bin/sh
# Render an HTML report in headless Chromium and print the DOM after its
# scripts ran (tests/test_report_browser.c reads the result).
#   sh tests/browser/render.sh REPORT.html [SCREENSHOT.png]
# Chromium runs with a new empty profile, no network (every host name is
# unresolvable, so a page that tried to fetch anything would show it
# broken), no GPU, no sandbox (containers), and virtual time so that the
# page's timers have run before the DOM is dumped.
# $TD_CHROMIUM overrides the browser (default: chromium on PATH);
# $TD_REPORT_SHOT_HEIGHT the window height in pixels (default 2400: the
# screenshot shows the top of a long page; docs/ screenshots use more).
set -eu
page=$1
shot=${2:-}
browser=${TD_CHROMIUM:-chromium}
profile=$(mktemp -d "${TMPDIR:-/tmp}/td-chromium.XXXXXX")
trap 'rm -rf "$profile"' EXIT INT TERM
case $page in /*) url="file://$page" ;; *) url="file://$(pwd)/$page" ;; esac
set -- --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --disable-dev-shm-usage --host-resolver-rules="MAP * ~NOTFOUND" \
    --user-data-dir="$profile" --virtual-time-budget=10000 --window-size=1200,${TD_REPORT_SHOT_HEIGHT:-2400}
if [ -n "$shot" ]; then
    timeout 120 "$browser" "$@" --screenshot="$shot" "$url" >"$profile/shot.log" 2>&1
fi
timeout 120 "$browser" "$@" --dump-dom "$url" 2>"$profile/dom.log"
