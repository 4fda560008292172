# The stick-phase resonance protocol of the scans (chosen_values.sh, plate_mass.sh,
# polydispersity.sh): scene `paper` with the given keys driven to t = 3000, P+ trains at 6 forks
# 2 ... 22 before the first slip after t = 2000 (the loading phase: micro-slips only).
#   source docs/validation/stick_job.sh
#   stick_job NAME "1.0, 2.0, ..." 'plates.bottom = "loaded"' ...   writes NAME.toml
# (trajectory NAME_traj.h5, results NAME.h5).
stick_job() {
  local name=$1 omegas=$2
  shift 2
  {
    printf '[trajectory]\nfile = "%s_traj.h5"\nuntil = 3000.0\nsnapshot_every = 10.0\n[scene]\n' "$name"
    printf '%s\n' "$@"
    printf '[slips]\nfrom = 2000.0\ncount = 1\n[forks]\noffsets = [2.0, 6.0, 10.0, 14.0, 18.0, 22.0]\n'
    printf '[pulses]\nomega = [%s]\nkinds = ["P+"]\ntau = 10.0\n[output]\nfile = "%s.h5"\n' "$omegas" "$name"
  } > "$name.toml"
}
