#!/usr/bin/env bash
# Instructions per step of the CPU engine on one benchmark case, one thread,
# counted by valgrind (callgrind): unlike a timing, the count does not move
# with whatever else the host runs, so it tells changes of a few percent
# apart on a machine whose speed wanders by ±20%. It is a count, not a time:
# it does not see cache misses or mispredicted branches, so report it beside
# timings, not instead of them.
#
# The benchmark runs twice, with 2 and with 6 timed steps after its 3 warm-up
# steps; the difference over 4 steps leaves out the set-up (building the
# particles, the first sort, the pair counts).
#
# Usage: benches/instructions.sh [CASE]   (from the repository root; CASE is
# a CHAN_BENCH value of benches/engine.rs, default duct15; needs valgrind)
set -euo pipefail
case=${1:-duct15}
cargo build --release --locked --bench engine
bin=$(cargo bench --locked --bench engine --no-run 2>&1 | sed -n 's/.*(\(target[^)]*\)).*/\1/p' | tail -1)
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
count() {
    CHAN_BENCH=$case CHAN_THREADS=1 CHAN_BENCH_ROUNDS=1 CHAN_BENCH_STEPS=$1 \
        valgrind --tool=callgrind --callgrind-out-file="$dir/out.$1" "$bin" --bench \
        2>&1 | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
# The two runs are independent: side by side on two cores.
count 2 >"$dir/n2" &
count 6 >"$dir/n6"
wait
n2=$(cat "$dir/n2")
n6=$(cat "$dir/n6")
echo "$case: $(((n6 - n2) / 4)) instructions per step (1 thread)"
