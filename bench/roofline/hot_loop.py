#!/usr/bin/python3
"""The hottest loops of one function in a perf profile, as counts per iteration and as AT&T
assembly for llvm-mca.

    hot_loop.py PERF_DATA FUNCTION OUT.s [N]

Reads `perf annotate --stdio` of FUNCTION, takes the N (default 1) backward branches whose loops
hold the most samples outside the loops nested in them (a loop over a block of pairs, or each
pass over a row's pairs), and prints for each, hottest first, the loop's instruction mix (512-bit
multiplies, adds and subtracts, divides, square roots, gathers, shuffles, moves, scalar), the
share of the function's samples inside the loop and inside loops nested in it, and writes the
loop's instructions, inner loops excluded, to OUT.s for the hottest and OUT.s with .2, .3, ...
before its suffix for the next (one pass of the loop's body, as llvm-mca takes it)."""
import collections
import re
import subprocess
import sys

data, function, out_path = sys.argv[1:4]
count = int(sys.argv[4]) if len(sys.argv) > 4 else 1
text = subprocess.run(["perf", "annotate", "-i", data, "--stdio", "-s", function],
                      capture_output=True, text=True, check=True).stdout
rows = []  # (address, percent, mnemonic, operands)
for line in text.splitlines():
    m = re.match(r"^\s*([0-9.]+)?\s*:\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
    if m:
        rows.append((int(m.group(2), 16), float(m.group(1) or 0), m.group(3), m.group(4)))
if not rows:
    sys.exit(f"hot_loop.py: no annotated instructions of {function} in {data}")
index = {a: k for k, (a, _, _, _) in enumerate(rows)}
loops = []  # (first, last) row indices of each backward branch's loop
for k, (a, _, op, args) in enumerate(rows):
    m = re.match(r"^([0-9a-f]+)\b", args)
    if op.startswith("j") and m and int(m.group(1), 16) < a and int(m.group(1), 16) in index:
        loops.append((index[int(m.group(1), 16)], k))
share = lambda lo, hi: sum(r[1] for r in rows[lo:hi + 1])
nested = lambda outer: [l for l in loops if outer[0] <= l[0] and l[1] <= outer[1] and l != outer]


def own_share(loop):  # samples in the loop outside the loops nested in it
    inside = set(k for lo, hi in nested(loop) for k in range(lo, hi + 1))
    return sum(rows[k][1] for k in range(loop[0], loop[1] + 1) if k not in inside)


def kind(op, args):
    wide = "zmm" in args
    if op in ("vmulpd", "vaddpd", "vsubpd", "vdivpd", "vsqrtpd"):
        return op + ("" if wide else " (narrower)")
    if op.startswith("vgather"):
        return "gather"
    if re.match(r"v(perm|unpck|shuf|insert|extract|align|blend)", op):
        return "shuffle"
    if re.match(r"v(mov|broadcast)", op):
        return "vector move, load or store"
    if op.startswith("v") or op.startswith("k"):
        return "other vector or mask"
    return "scalar, integer or branch"


def report(loop, path):
    first, last = loop
    inner = nested(loop)
    in_inner = lambda k: any(lo <= k <= hi for lo, hi in inner)
    body = [rows[k] for k in range(first, last + 1) if not in_inner(k)]
    mix = collections.Counter(kind(op, args) for _, _, op, args in body)
    print(f"loop {hex(rows[first][0])} .. {hex(rows[last][0])}: {share(first, last):.1f}% of {function}'s samples, "
          f"{len(body)} instructions outside its inner loops ({sum(share(lo, hi) for lo, hi in inner):.1f}% of the "
          f"samples in {len(inner)} inner loop(s) of {sum(hi - lo + 1 for lo, hi in inner)} instructions)")
    for name, n in sorted(mix.items()):
        print(f"  {name}: {n}")
    with open(path, "w") as out:
        for _, _, op, args in body:
            args = re.sub(r"\s*<[^>]*>", "", args).split("#")[0].strip()
            if op.startswith("j"):
                args = ".Lnext"  # llvm-mca does not follow branches: any label will do
            out.write(f"{op} {args}\n")
        out.write(".Lnext:\n")


stem, dot, suffix = out_path.rpartition(".")
for rank, loop in enumerate(sorted(set(loops), key=own_share, reverse=True)[:count], start=1):
    report(loop, out_path if rank == 1 else (f"{stem}.{rank}.{suffix}" if dot else f"{out_path}.{rank}"))
