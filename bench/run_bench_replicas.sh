#!/usr/bin/env bash
# Replica benchmark (bench/bench_replicas.cpp): driven step vs reference, perturbed and
# relaxation replicas, what skipping unneeded outputs saves, the reference cache over one
# fork's frequency sweep, and batched against solo replicas: the reference and 15 P+ trains
# from one fork, alone and as respond_all runs them (batches of 8 lanes), in CPU seconds of
# the thread, side by side, best of 5 each; it prints `batched_vs_solo X` (replica steps/s
# per core, batched over solo) and `batched_equals_solo yes` when every lane's final state
# equals its solo run bit for bit (and fails otherwise). Then `batch_width N R`: N replicas of
# one k per fork (the reference and N - 1 trains) at each of as many forks, 1 apart and ending
# at t0, as a sweep's unit of fork tasks takes with such tasks (8 for N = 5 and 13, 3 for 8 and
# 16; --batch-forks and --batch-fork-spacing set them), run as that unit runs them (lanes filled
# across the forks), alternated with the same replicas alone; R is the median
# of 5 pairs' ratios, the spread beside it, and every response must equal its solo one. One
# core; about 2 minutes with the defaults on the project's 2-core machine; `--batched-only`
# runs the batched comparisons alone (75 s).
#
#   bench/run_bench_replicas.sh [BUILD_DIR] [bench_replicas arguments...]   (default: build)
#
# e.g. bench/run_bench_replicas.sh build --tau 10 --frequencies 16 --set grains.n=500
# SKIP_BUILD=1 uses BUILD_DIR as it is. The full output is kept in BUILD_DIR/bench_replicas.txt;
# its last line is the command that reproduces the figures.
set -euo pipefail

cd "$(dirname "$0")/.."
build=${1:-build}
shift || true

# shellcheck source=bench/build_targets.sh
source bench/build_targets.sh
build_targets "$build" bench_replicas

"$build/bench_replicas" "$@" | tee "$build/bench_replicas.txt"
# every bitwise check must hold
if awk '$1 ~ /^check_/ && $2 != 1 { bad = 1; print "CHECK FAILED: " $0 > "/dev/stderr" } END { exit !bad }' \
  "$build/bench_replicas.txt"; then
  exit 1
fi
