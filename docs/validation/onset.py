#!/usr/bin/python3
"""The onset of every slip above a size (default 0.1 d) of a trajectory, from `slipfork series`
and `slipfork slips`: how far the plate moved 10 time units after t_s, how long it took to cover
10% of the slip, and the exponential growth rate of V_x over the onset (the least-squares slope
of ln V_x from t_s, where V_x crosses slips.threshold, until it reaches 1e-2 or 30 units have
passed). Prints CSV size,t_s,moved_in_10,time_to_10pct,growth_rate.

    onset.py SERIES.csv SLIPS.csv [--min-size 0.1]
"""
import argparse
import bisect
import csv
import math


def onsets(series_path, slips_path, min_size=0.1):
    series = list(csv.DictReader(open(series_path)))
    t = [float(r["t"]) for r in series]
    X = [float(r["X"]) for r in series]
    V = [float(r["V_x"]) for r in series]
    out = []
    for s in csv.DictReader(open(slips_path)):
        size, ts = float(s["size"]), float(s["t_start"])
        if size < min_size:
            continue
        k0 = bisect.bisect_left(t, ts)
        k10 = min(bisect.bisect_left(t, ts + 10), len(t) - 1)
        k = k0
        while k < len(t) - 1 and X[k] - X[k0] < 0.1 * size:
            k += 1
        pts = [(t[q] - ts, math.log(V[q])) for q in range(k0, len(t)) if t[q] < ts + 30 and 0 < V[q] < 1e-2]
        rate = float("nan")
        if len(pts) >= 5:
            mx, my = sum(x for x, _ in pts) / len(pts), sum(y for _, y in pts) / len(pts)
            rate = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
        out.append((size, ts, X[k10] - X[k0], t[k] - ts, rate))
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("series")
    parser.add_argument("slips")
    parser.add_argument("--min-size", type=float, default=0.1)
    a = parser.parse_args()
    print("size,t_s,moved_in_10,time_to_10pct,growth_rate")
    for size, ts, moved, onset, rate in onsets(a.series, a.slips, a.min_size):
        print(f"{size:.4g},{ts:g},{moved:.3g},{onset:.1f},{rate:.3f}")
