#!/usr/bin/env bash
# Layering next to the plates against grain size spread: scene `paper` with
# the given bottom plate (BOTTOM, default loaded) at polydispersity 0, 0.1 and
# 0.2, driven to t = 500; the z-density profile at t = 500 (slipfork profile,
# bins of 0.1 d), and how layered it is: the density's largest value and its
# standard deviation over z in [1, W - 1], relative to its mean there.
#   bash docs/validation/polydispersity.sh   (writes docs/validation/out/poly/*)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin="$root/build/slipfork"
out="$root/docs/validation/out/poly"
bottom=${BOTTOM:-loaded}
mkdir -p "$out"
cd "$out"
echo "bottom,polydispersity,W,peak_over_mean,std_over_mean,first_peak_z"
for delta in 0.0 0.1 0.2; do
  name="${bottom}_poly$delta"
  [ -f "$name.h5" ] || "$bin" run --set plates.bottom="$bottom" --set grains.polydispersity="$delta" --until 500 \
    --out "$name.h5" 2> "$name.log"
  "$bin" profile "$name.h5" --at 500 --bin 0.1 > "$name.profile.csv" 2>> "$name.log"
  /usr/bin/python3 - "$bottom" "$delta" "$name.profile.csv" <<'PY'
import csv, sys
rows = [(float(r["z"]), float(r["density"])) for r in csv.DictReader(open(sys.argv[3]))]
W = rows[-1][0] + 0.05
inner = [d for z, d in rows if 1.0 <= z <= W - 1.0]
mean = sum(inner) / len(inner)
std = (sum((d - mean) ** 2 for d in inner) / len(inner)) ** 0.5
first = max((d, z) for z, d in rows if z < 1.5)[1]
print(f"{sys.argv[1]},{sys.argv[2]},{W:.2f},{max(d for z, d in rows) / mean:.2f},{std / mean:.2f},{first:.2f}")
PY
done
