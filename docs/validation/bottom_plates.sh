#!/usr/bin/env bash
# The bottom plate, fixed against loaded, in the earlier demo's protocol, as two
# campaigns over seeds x bottom plates: scene `paper` driven to t = 2000 for each
# seed, the first two slips of 0.01 to 0.05 d, P+ trains (alpha 0.02, tau 10)
# forked every 4 time units over the 120 before each, at 18 frequencies from 1
# to 9. For a loaded bottom the pulse pushes both plates (pulses.plates =
# "both") or the top only ("top").
#   bash docs/validation/bottom_plates.sh          (SEEDS="1 2 3", NP=2)
# Prints the resonance of each slip (slipfork resonance) and over the seeds
# (--ensemble), and writes docs/validation/out/bottom/*.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=docs/validation/stick_job.sh
source "$root/docs/validation/stick_job.sh"
enter_scan bottom
seeds=$(echo "${SEEDS:-1 2 3}" | sed 's/ /, /g')
# The loaded trajectories are those of run.sh's campaign over seeds 1-3 (kinds_seeds.toml: the
# same scene, length and snapshot spacing): where it has driven them, copies, not a second drive
# (the sweep refuses a copy whose scene is not the job's, and drives on one that stops short).
for seed in ${SEEDS:-1 2 3}; do
  driven="$root/docs/validation/out/loaded/seeds_traj_seed$seed.h5"
  [ -f "bottom_traj_loaded_seed$seed.h5" ] || [ ! -f "$driven" ] || cp "$driven" "bottom_traj_loaded_seed$seed.h5"
done
campaign() {  # name plates variants...: the demo's protocol (jobs/examples/demo.toml) on seeds x variants
  local name=$1 plates=$2 variant
  shift 2
  {
    printf '[trajectory]\nfile = "bottom_traj.h5"\nuntil = 2000.0\nsnapshot_every = 10.0\n'
    printf '[ensemble]\nseeds = [%s]\n' "$seeds"
    for variant in "$@"; do printf '[[variants]]\nname = "%s"\nplates.bottom = "%s"\n' "$variant" "$variant"; done
    printf '[slips]\nmin_size = 0.01\nmax_size = 0.05\ncount = 2\n'
    printf '[forks]\nfrom = "previous_slip"\nprevious_min_size = 0.01\nwindow = 120.0\nspacing = 4.0\n'
    printf '[pulses]\nomega = [1.0, 1.5, 2.0, 2.5, 2.75, 3.0, 3.25, 3.5, 4.0, 4.5, 5.0, 5.25, 5.5, 5.75, 6.0, 6.5, 7.5, 9.0]\n'
    printf 'kinds = ["P+"]\nalpha = [0.02]\ntau = 10.0\nplates = "%s"\n[output]\nfile = "%s.h5"\n' "$plates" "$name"
  } > "$name.toml"
  sweep_once "$name"
  "$bin" resonance "$name.h5" | awk -v name="$name" 'NR > 1 {print name "," $0}'
  "$bin" resonance --ensemble "$name.h5" | awk -v name="$name" 'NR > 1 {print name ",over seeds," $0}'
}
echo "campaign,variant,seed,slip,kind,shape,alpha,omega_tr,omega_tr_err,...; campaign,over seeds,variant,kind,shape,alpha,seeds,slips,omega_tr,omega_tr_sem,ci95_low,ci95_high"
# a pulse on both plates, then on the top only (the loaded bottom's trajectories shared: the same file and variant)
campaign bottom_both both fixed loaded
campaign bottom_top top loaded
