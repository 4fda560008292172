#!/usr/bin/env bash
# The contact kernels against this core's limits:
#   bash bench/run_roofline.sh [BUILD_DIR]      (default: build; needs gcc, perf, llvm-mca: Debian
#                                                linux-perf and llvm)
# 1. the clock (bench/roofline/clock.c: a chain of dependent adds, one per cycle) and the
#    throughput and latency of 512-bit multiply, add, divide, square root and gather, and the
#    throughput of multiplies and adds side by side
#    (bench/roofline/ports.c); how many multiplies waiting on one result the core holds while
#    it runs on, and the 512-bit store and load throughput (bench/roofline/window.c);
# 2. the driven step (bench_engine, scene `paper`) under `perf record -e cpu-clock` (this
#    machine exposes no hardware counters): its rate, the contacts per step, and the hot
#    loop of the AVX-512 contact law (bench/roofline/hot_loop.py): its instruction mix per
#    block of 8 contacts, then llvm-mca's estimate of the block;
# 3. the same for the two passes of the 8-lane batched kernel (bench_replicas --batched-only),
#    whose profile also holds the solo runs it is compared with.
# LLVM 14 has no Zen 4 or Zen 5 model: llvm-mca runs the Ice Lake server model, the nearest
# with AVX-512; its cycles are a second opinion on what bounds the block, not this core's.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
gcc -O2 bench/roofline/clock.c -o "$work/clock"
gcc -O2 -mavx512f -mavx512dq bench/roofline/ports.c -o "$work/ports"
gcc -O2 -mavx512f bench/roofline/window.c -o "$work/window"
ghz=$("$work/clock" | awk '{print $2}')
echo "clock_GHz $ghz"
"$work/ports" "$ghz"
"$work/window" "$ghz"
(cd "$work" && perf record -q -e cpu-clock -F 4000 -o driven.data "$OLDPWD/$build/bench_engine" --t0 50 --steps 20000 \
  --repeat 1 --data "$work/fault.data" > driven.txt 2> /dev/null)
grep -E "^slipfork_steps_per_s|^slipfork_contacts_s|^pairs_in_contact|^near_pairs" "$work/driven.txt"
share=$(perf report -i "$work/driven.data" --stdio 2> /dev/null | awk '/evaluate_avx512/ && !seen {sub("%", "", $1); print $1; seen = 1}')
echo "evaluate_avx512_share_percent $share"
awk -v ghz="$ghz" -v share="$share" '$1 == "slipfork_steps_per_s" {rate = $2} $1 == "pairs_in_contact" {n = $2}
  END {ns = 1e9 / rate * share / 100 / n; printf "driven_law_ns_per_contact %.2f\ndriven_law_cycles_per_block_of_8 %.0f\n", ns, 8 * ns * ghz}' \
  "$work/driven.txt"
/usr/bin/python3 bench/roofline/hot_loop.py "$work/driven.data" "slipfork::(anonymous namespace)::evaluate_avx512" "$work/driven.s"
for it in 1 100; do
  echo "llvm-mca_driven_block iterations $it: $(llvm-mca -mcpu=icelake-server -iterations=$it "$work/driven.s" 2> /dev/null | awk '/Total Cycles/ {print $3}') cycles"
done
llvm-mca -mcpu=icelake-server -iterations=100 -bottleneck-analysis "$work/driven.s" 2> /dev/null | grep -E "Resource Pressure  |Register Dependencies"
(cd "$work" && perf record -q -e cpu-clock -F 2000 -o batched.data "$OLDPWD/$build/bench_replicas" --batched-only \
  --batch-lanes 8 --batch-widths 8 --batch-forks 1 --repeat 1 --t0 50 > batched.txt 2> /dev/null)
grep -E "^batch_width 8|^batched_equals_solo" "$work/batched.txt"
# its two passes over a row's pairs, the hotter first
/usr/bin/python3 bench/roofline/hot_loop.py "$work/batched.data" "slipfork::(anonymous namespace)::lane_forces_avx512<8>" "$work/batched.s" 2
for pass in "$work/batched.s" "$work/batched.2.s"; do
  for it in 1 100; do
    echo "llvm-mca_batched_pass $(basename "$pass") iterations $it: $(llvm-mca -mcpu=icelake-server -iterations=$it "$pass" 2> /dev/null | awk '/Total Cycles/ {print $3}') cycles"
  done
  llvm-mca -mcpu=icelake-server -iterations=100 -bottleneck-analysis "$pass" 2> /dev/null | grep -E "Resource Pressure  |Register Dependencies"
done
echo "reproduce: bash bench/run_roofline.sh $build"
