#!/usr/bin/env bash
# Sweep benchmark: fork tasks per second of `slipfork sweep` at P = 1, 2, 3 ranks, the parallel
# efficiency, a bitwise check of the tables across P, and (DEMO=1, the default) the wall time
# of the built-in demo under `mpirun -np 2`.
#
#   bench/run_bench_sweep.sh [BUILD_DIR]        (default: build)
#
# Environment: RANKS="1 2 3" (the rank counts timed), REPEAT=3 (runs per P, interleaved over the
# rank counts, the fastest counts: other work on the shared machine falls on every P alike),
# DEMO=0 skips the demo (about 20 s here), SKIP_BUILD=1 uses BUILD_DIR as it is, WORK=DIR
# (default BUILD_DIR/bench_sweep; wiped first).
#
# What is timed: only the sweep over an existing trajectory. A small scene (200 grains, so
# W ~ 3, drive.vd = 0.1 so large slips come every ~Lx / v_d = 200) is driven once to t = 1500
# with `slipfork run`; each P then runs in a fresh directory holding a copy of that file and a
# job whose trajectory.until is the file's end, so no driving happens: rank 0 reads the slips
# from the stored series and queues the tasks (one task = one fork time: the replay from the
# snapshot before it, the shared reference replicas, and every perturbed replica of the fork).
#   tasks: 3 slips x 10 fork times = 30; per task 8 frequencies (n = 1..1000 pulses over
#   tau = 10, log-spaced, so k = 1,1,1,1,1,2,4,10) x 2 kinds (P+, P-) = 16 perturbed replicas
#   + 4 references (k = 1, 2, 4, 10): 59 x 2000 replica steps per task, plus the replay.
# With P > 1, rank 0 is the master (drives, hands out tasks, writes the results) and, once the
# trajectory is driven (here at once), runs tasks too (jobs/sweep.cpp). The efficiency is given
# per rank, rate(P) / (P rate(1)), and per non-master rank, rate(P) / ((P - 1) rate(1)).
set -euo pipefail

cd "$(dirname "$0")/.."
root=$PWD
build=${1:-build}
[[ "$build" = /* ]] || build=$root/$build
ranks_list=${RANKS:-1 2 3}
work=${WORK:-$build/bench_sweep}

# shellcheck source=bench/build_targets.sh
source bench/build_targets.sh
build_targets "$build" slipfork
exe=$build/slipfork

# Open MPI refuses root unless told.
if [[ $(id -u) = 0 ]]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi

rm -rf "$work"
mkdir -p "$work/trajectory"

now() { date +%s.%N; }

echo "== machine"
echo "host $(hostname), $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')), load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "note: shared machine; other work may run beside this benchmark, so wall times carry its noise"
echo "slipfork $("$exe" --version), $(mpirun --version 2>/dev/null | head -1)"

echo "== trajectory (made once, not timed in the rates)"
until=1500
t0=$(now)
(cd "$work/trajectory" &&
  "$exe" run --set grains.n=200 --set drive.vd=0.1 --until $until --out traj.h5 2>run.log)
t1=$(now)
printf 'slipfork run --set grains.n=200 --set drive.vd=0.1 --until %s: %.1f s\n' $until "$(echo "$t1 - $t0" | bc -l)"
echo "large slips (size >= 5) stored:"
"$exe" slips "$work/trajectory/traj.h5" | awk -F, 'NR > 1 && $3 >= 5 { printf "  t_s = %s, size %s\n", $1, $3 }'

cat >"$work/trajectory/job.toml" <<EOF
# bench/run_bench_sweep.sh: 3 slips x 10 forks x 8 frequencies x 2 kinds over an existing trajectory
[trajectory]
file = "traj.h5"
until = $until.0

[scene]
grains.n = 200
drive.vd = 0.1

[slips]
min_size = 5.0
count = 3

[forks]
window = 10.0
spacing = 1.0

[pulses]
pulses = { from = 1.0, to = 1000.0, count = 8, spacing = "log" }
kinds = ["P+", "P-"]
shapes = ["train"]
alpha = [0.02]
tau = 10.0

[reduce]
beta = 0.2

[output]
file = "results.h5"
EOF

repeat=${REPEAT:-3}
[[ "$repeat" =~ ^[1-9][0-9]*$ ]] || { echo "REPEAT: expected a positive integer, got '$repeat'" >&2; exit 2; }
echo "== sweep, one fresh directory per P and run ($repeat runs per P, interleaved; the fastest counts)"
declare -A wall tasks replicas cpu
for run in $(seq "$repeat"); do
for p in $ranks_list; do
  dir=$work/P$p
  [[ $run = 1 ]] || dir=$work/P$p.run$run
  mkdir -p "$dir"
  cp "$work/trajectory/traj.h5" "$work/trajectory/job.toml" "$dir/"
  # a finished `slipfork run` leaves one file; segments, where a file still has them
  if [ -d "$work/trajectory/traj.h5.seg" ]; then cp -r "$work/trajectory/traj.h5.seg" "$dir/"; fi
  if [[ $p = 1 ]]; then cmd=("$exe" sweep job.toml)
  else cmd=(mpirun --oversubscribe -np "$p" "$exe" sweep job.toml); fi
  t0=$(now)
  (cd "$dir" && /usr/bin/time -f '%U %S' -o cpu.txt "${cmd[@]}" >table.csv 2>sweep.log)
  t1=$(now)
  this_wall=$(echo "$t1 - $t0" | bc -l)
  this_cpu=$(awk '{ print $1 + $2 }' "$dir/cpu.txt")
  if [[ -z "${wall[$p]:-}" ]] || (( $(echo "$this_wall < ${wall[$p]}" | bc -l) )); then
    wall[$p]=$this_wall
    cpu[$p]=$this_cpu
  fi
  (cd "$dir" && "$exe" status results.h5 >status.txt && "$exe" table results.h5 --curves >curves.csv)
  tasks[$p]=$(sed -n 's/^tasks (fork times) done: \([0-9]*\) of.*/\1/p' "$dir/status.txt")
  replicas[$p]=$(sed -n 's/^replicas done: \([0-9]*\) of.*/\1/p' "$dir/status.txt")
  failed=$(sed -n 's/^failed tasks: //p' "$dir/status.txt")
  [[ $failed = 0 ]] || { echo "P=$p: $failed failed tasks" >&2; cat "$dir/status.txt" >&2; exit 1; }
  cmp -s "$dir/traj.h5" "$work/trajectory/traj.h5" || { echo "P=$p changed the trajectory file" >&2; exit 1; }
  printf 'P=%s run %s: %s  ->  %.2f s wall, %s tasks, %s replicas, %.1f s CPU (all ranks; mpirun included)\n' \
    "$p" "$run" "${cmd[*]}" "$this_wall" "${tasks[$p]}" "${replicas[$p]}" "$this_cpu"
  grep 'replica steps/s' "$dir/sweep.log" | tail -1 | sed 's/^/      last progress line: /'
  if [[ $run != 1 ]]; then  # every run gives the same tables
    for f in table.csv curves.csv; do
      cmp -s "$work/P$p/$f" "$dir/$f" || { echo "DIFFER: P$p/$f vs $dir/$f" >&2; exit 1; }
    done
  fi
done
done

echo "== rates"
first=${ranks_list%% *}
base=$(echo "${tasks[$first]} / ${wall[$first]}" | bc -l)
printf '%-3s %-8s %-8s %-8s %-10s %-14s %-14s\n' P workers wall_s tasks tasks/s eff_per_rank eff_per_worker
for p in $ranks_list; do
  workers=$((p > 1 ? p - 1 : 1))
  rate=$(echo "${tasks[$p]} / ${wall[$p]}" | bc -l)
  printf '%-3s %-8s %-8.2f %-8s %-10.3f %-14.3f %-14.3f\n' "$p" "$workers" "${wall[$p]}" "${tasks[$p]}" "$rate" \
    "$(echo "$rate / ($p * $base)" | bc -l)" "$(echo "$rate / ($workers * $base)" | bc -l)"
done
echo "(the fastest of $repeat runs per P; efficiencies relative to P=$first; replica work per task is the same at every P)"

echo "== tables across P"
ok=1
for p in $ranks_list; do
  for f in table.csv curves.csv; do
    if cmp -s "$work/P$first/$f" "$work/P$p/$f"; then :; else ok=0; echo "DIFFER: P$first/$f vs P$p/$f"; fi
  done
done
if [[ $ok = 1 ]]; then
  echo "advance-time table and response curves byte-identical at P = $ranks_list and over the $repeat runs of each ($(wc -l <"$work/P$first/table.csv") and $(wc -l <"$work/P$first/curves.csv") lines)"
fi
echo "advance-time table (P=$first):"
cat "$work/P$first/table.csv"

if [[ "${DEMO:-1}" = 1 ]]; then
  echo "== built-in demo: mpirun -np 2 slipfork sweep (empty directory: prepares and drives the 1000-grain scene)"
  dir=$work/demo
  mkdir -p "$dir"
  t0=$(now)
  (cd "$dir" && /usr/bin/time -f '%U %S' -o cpu.txt mpirun --oversubscribe -np 2 "$exe" sweep >table.csv 2>sweep.log)
  t1=$(now)
  grep -E '^(prepared|sweep: (driving done|slip))' "$dir/sweep.log" | sed 's/^/  /'
  grep 'replica steps/s' "$dir/sweep.log" | tail -1 | sed 's/^/  last progress line: /'
  (cd "$dir" && "$exe" status demo_results.h5)
  printf 'demo wall time: %.1f s (%.1f s CPU, both ranks)\n' "$(echo "$t1 - $t0" | bc -l)" "$(awk '{ print $1 + $2 }' "$dir/cpu.txt")"
  echo "demo table:"
  cat "$dir/table.csv"
fi

[[ $ok = 1 ]] || { echo "tables differ across P" >&2; exit 1; }
echo "== reproduce: RANKS=\"$ranks_list\" REPEAT=$repeat DEMO=${DEMO:-1} bash bench/run_bench_sweep.sh ${1:-build}   (all files under $work)"
