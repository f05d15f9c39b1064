#!/usr/bin/env bash
# The GPU checks in one run, for a machine with a real GPU: the GPU tests
# (which must not skip), then particle-steps/s of the GPU backend on the 2D
# plates, the 3D duct at the paper's resolution and a 2M-particle 3D duct,
# with evaluations per step and pairs/s.
# Usage: benches/gpu-check.sh   (from the repository root)
set -euo pipefail
cargo build --release --benches --tests
CHAN_REQUIRE_GPU=1 cargo test --release --test gpu --test gpu_engine
CHAN_REQUIRE_GPU=1 cargo test --release --test engine gpu_
for case in 2d 3d big; do
    CHAN_BACKEND=gpu CHAN_BENCH=$case cargo bench --bench engine 2>&1 | grep particle-steps
done
