#!/usr/bin/env bash
# Two builds of the engine benchmark timed side by side: A pinned to one
# core and B to the other at the same time, the cores swapped every round,
# one thread each. On a host whose speed wanders by ±20% from one minute to
# the next (docs/performance.md), two binaries timed one after the other
# compare the host's moments, not the code; run side by side they share the
# same moment, and their ratio held within a few percent from round to
# round where the alternating timings did not tell 7% apart.
#
# Usage: benches/side-by-side.sh CASE ROUNDS BENCH_A BENCH_B
#   CASE: a CHAN_BENCH value of benches/engine.rs (duct15, expansion3d, ...)
#   BENCH_A, BENCH_B: benchmark executables (`cargo bench --bench engine
#   --no-run` prints the path; copy each build's aside before the next).
# CHAN_BENCH_ROUNDS (default 2) sets each run's timed rounds (the best is
# kept). Prints each round's particle-steps/s and the mean ratio B/A. Both
# cores are taken: run nothing else meanwhile.
set -euo pipefail
if [ $# -ne 4 ]; then
    sed -n '2,17p' "$0" >&2
    exit 2
fi
case=$1
rounds=$2
a=$(realpath "$3")
b=$(realpath "$4")
cd "$(dirname "$0")/.."
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
one() { # BIN CORE OUT
    CHAN_BENCH=$case CHAN_THREADS=1 CHAN_BENCH_ROUNDS=${CHAN_BENCH_ROUNDS:-2} \
        taskset -c "$2" "$1" --bench 2>&1 |
        sed -n 's/.* \([0-9.e+]*\) particle-steps\/s.*/\1/p' | head -1 >"$3"
}
sum=0
for r in $(seq "$rounds"); do
    if [ $((r % 2)) = 1 ]; then ca=0 cb=1; else ca=1 cb=0; fi
    one "$a" $ca "$dir/a" &
    one "$b" $cb "$dir/b"
    wait
    va=$(cat "$dir/a")
    vb=$(cat "$dir/b")
    if [ -z "$va" ] || [ -z "$vb" ]; then
        echo "round $r: a benchmark printed no particle-steps/s" >&2
        exit 1
    fi
    ratio=$(awk -v a="$va" -v b="$vb" 'BEGIN { printf "%.4f", b / a }')
    echo "round $r: A $va (core $ca), B $vb (core $cb), B/A $ratio"
    sum=$(awk -v s="$sum" -v x="$ratio" 'BEGIN { print s + x }')
done
awk -v s="$sum" -v n="$rounds" -v c="$case" 'BEGIN { printf "%s: B/A %.4f, mean of %d rounds\n", c, s / n, n }'
