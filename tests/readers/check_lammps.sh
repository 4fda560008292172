#!/usr/bin/env bash
# LAMMPS reads slipfork's data export: runs a small trajectory, exports a
# snapshot as a LAMMPS data file, read_data's it with `lmp` (Debian package
# `lammps`) in a 3-line input and compares LAMMPS's atom count with the
# grains + plate spheres of the export (and of slipfork's own scene). It then
# starts a trajectory from that data file (`run --from-data`) and checks that
# its re-export is the same file after the title line. Exits non-zero on any
# mismatch. Not part of ctest: CI may not have lammps.
#   bash tests/readers/check_lammps.sh [BUILD_DIR]   (default build; LMP=... picks the binary)
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
slipfork="$build/slipfork"
LMP=${LMP:-lmp}
[ -x "$slipfork" ] || { echo "check_lammps: no $slipfork (build first, or pass the build directory)" >&2; exit 2; }
command -v "$LMP" >/dev/null || { echo "check_lammps: no LAMMPS binary '$LMP' (apt-get install lammps)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
scene=(--set grains.n=200 --set box.lx=8 --set box.ly=5 --set drive.vd=0.1)

"$slipfork" run "${scene[@]}" --until 2 --snapshot-every 1 --out "$work/t.h5" 2>/dev/null
"$slipfork" export "$work/t.h5" --at 2 --format lammps-data -o "$work/t.data"

# grains (type 2) + plate spheres (types 1 and 3), counted in the export's Atoms section
expected=$(awk '/^Atoms/{a=1; next} /^Velocities/{a=0} a && NF>=7 {n++} END{print n+0}' "$work/t.data")
declared=$(awk '$2=="atoms"{print $1; exit}' "$work/t.data")
grains=$(awk '/^Atoms/{a=1; next} /^Velocities/{a=0} a && NF>=7 && $2==2 {n++} END{print n+0}' "$work/t.data")

cat >"$work/read.in" <<IN
atom_style sphere
read_data $work/t.data
print "atoms_read \$(atoms)"
IN
(cd "$work" && OMP_NUM_THREADS=1 "$LMP" -in read.in -log none -echo none -screen lmp.out >/dev/null 2>&1) || {
  echo "check_lammps: lmp failed to read the export:" >&2; cat "$work/lmp.out" >&2; exit 1; }
read_count=$(awk '$1=="atoms_read"{print $2}' "$work/lmp.out")

echo "export: $declared atoms declared, $expected in Atoms ($grains grains, $((expected - grains)) plate spheres); LAMMPS read_data: ${read_count:-none}"
status=0
[ "$grains" = 200 ] || { echo "check_lammps: $grains grains in the export, expected 200" >&2; status=1; }
[ "$declared" = "$expected" ] || { echo "check_lammps: header says $declared atoms, Atoms has $expected" >&2; status=1; }
[ "${read_count:-x}" = "$expected" ] || { echo "check_lammps: LAMMPS read ${read_count:-no} atoms, the export has $expected" >&2; status=1; }

# and back: the data file starts a trajectory whose t = 0 exports to the same lines
"$slipfork" run --from-data "$work/t.data" --set box.lx=8 --set box.ly=5 --until 0.5 --out "$work/back.h5" 2>/dev/null
"$slipfork" export "$work/back.h5" --at 0 --format lammps-data -o "$work/back.data"
if cmp -s <(tail -n +2 "$work/t.data") <(tail -n +2 "$work/back.data"); then
  echo "run --from-data: the re-export at t = 0 equals the export after its title line"
else
  echo "check_lammps: the re-export of run --from-data differs from the export" >&2; status=1
fi
[ "$status" = 0 ] && echo "check_lammps: OK"
exit "$status"
