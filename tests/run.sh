#!/bin/sh
# Runs every test binary given as an argument and prints one summary line,
# "N passed, N failed", counting test cases.  Each binary reports its own
# counts on a line "td-summary: PASSED FAILED" (see tests/support/tdtest.h).
# With TD_VALGRIND=1 each binary runs under valgrind memcheck and any error
# or definite leak counts as a failure of that binary.
# OpenBLAS (Debian's libopenblas0, .ci/packages) starts its worker
# threads when it is loaded, before a program's main: one thread keeps the
# tests' numbers the same from run to run, and leaves no thread that could
# take a signal before the program has installed its handlers (under ASan
# its workers did not keep the blocked mask: a SIGTERM pending at exec
# killed simulate, tests/test_simulate_commit.c).
OPENBLAS_NUM_THREADS=1
export OPENBLAS_NUM_THREADS
passed=0
failed=0
broken=""
log=$(mktemp)
for t in "$@"; do
    if [ "${TD_VALGRIND:-0}" = 1 ]; then
        valgrind --quiet --error-exitcode=99 --leak-check=full \
            --errors-for-leak-kinds=definite,indirect \
            --suppressions="$(dirname "$0")/valgrind.supp" "$t" >"$log" 2>&1
    else
        "$t" >"$log" 2>&1
    fi
    rc=$?
    cat "$log"
    line=$(grep '^td-summary:' "$log" | tail -n 1)
    if [ -z "$line" ] || [ $rc -gt 1 ]; then
        # A crash, a sanitizer report or a valgrind error: the binary as a
        # whole counts as one failed test.
        echo "FAILED: $t exited with status $rc"
        failed=$((failed + 1))
        broken="$broken $t"
        if [ -n "$line" ]; then
            passed=$((passed + $(echo "$line" | awk '{print $2}')))
        fi
        continue
    fi
    p=$(echo "$line" | awk '{print $2}')
    f=$(echo "$line" | awk '{print $3}')
    passed=$((passed + p))
    failed=$((failed + f))
    [ "$f" -gt 0 ] && broken="$broken $t"
done
rm -f "$log"
[ -n "$broken" ] && echo "failing:$broken"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
