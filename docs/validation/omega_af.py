#!/usr/bin/python3
"""The fault width and the acoustic-fluidization frequency of a trajectory (SPEC):
W = mean of the `W` column of `slipfork series` over t > --after, rho = N m / (Lx Ly W),
omega_af = (pi / W) sqrt(k_n / (6 d rho)) (m = d = 1). Prints "W omega_af".

    omega_af.py SERIES.csv --kn 1350 --n 1000 [--lx 20 --ly 5] [--after 1000]
"""
import argparse
import csv
import math

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("series")
parser.add_argument("--kn", type=float, required=True)
parser.add_argument("--n", type=int, required=True)
parser.add_argument("--lx", type=float, default=20.0)
parser.add_argument("--ly", type=float, default=5.0)
parser.add_argument("--after", type=float, default=1000.0)
a = parser.parse_args()
widths = [float(r["W"]) for r in csv.DictReader(open(a.series)) if float(r["t"]) > a.after]
W = sum(widths) / len(widths)
rho = a.n / (a.lx * a.ly * W)
print(f"{W:.4f} {math.pi / W * math.sqrt(a.kn / (6 * rho)):.4f}")
