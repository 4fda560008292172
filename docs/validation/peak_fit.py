#!/usr/bin/env python3
"""A reference for omega_tr from many frequencies: the vertex of the least-squares parabola in
ln omega through the fork-averaged response at every frequency within HALF of the largest mean,
with its bootstrap error over the forks (400 resamples).

usage: peak_fit.py [--half H] RESULTS.h5 [RESULTS.h5 ...]

The results files must be sweeps of one trajectory and one pulse (kind, shape, alpha, tau); their
responses are pooled per slip, fork and omega. A replica is a pure function of its fork and its
pulse, so a response two files both hold must be the same number. The script stops (exit 2) if
the files hold more than one trajectory or pulse, or two different responses to one replica.
Prints CSV slip,omega_peak,omega_peak_err,frequencies,forks."""
import argparse
import sys

import h5py
import numpy as np


def refuse(message):  # bad input: exit 2, as slipfork does
    print(f"peak_fit.py: {message}", file=sys.stderr)
    sys.exit(2)


def pooled(paths):
    data = {}  # slip -> fork step -> omega -> response
    pulse = None  # (trajectory, kind, shape, alpha, tau) of every row
    for path in paths:
        with h5py.File(path, "r") as f:
            r = f["results"]
            for row in zip(r["trajectory"][:], r["kind"][:], r["shape"][:], r["alpha"][:], r["tau"][:]):
                row = tuple(x.item() for x in row)
                if pulse is not None and row != pulse:
                    refuse(f"{path}: a result of trajectory, kind, shape, alpha, tau {row}, where "
                           f"the others are {pulse}: give sweeps of one trajectory and one pulse")
                pulse = row
            for slip, fork, omega, y in zip(r["slip"][:], r["fork_step"][:], r["omega"][:], r["response"][:]):
                row = data.setdefault(int(slip), {}).setdefault(int(fork), {})
                if float(omega) in row and row[float(omega)] != float(y):
                    refuse(f"{path}: slip {slip} fork step {fork} omega {omega}: response "
                           f"{y!r} differs from {row[float(omega)]!r} in an earlier file")
                row[float(omega)] = float(y)
    return data


def vertex(u, mean, half):
    top = int(np.argmax(mean))
    near = np.abs(u - u[top]) <= half
    a, b, _ = np.polyfit(u[near], mean[near], 2)
    return np.exp(-b / (2 * a)) if a < 0 else np.nan


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--half", type=float, default=0.05, help="half-width of the fit in ln omega")
    parser.add_argument("results", nargs="+")
    args = parser.parse_args()
    rng = np.random.default_rng(0x736C6970)
    data = pooled(args.results)
    print("slip,omega_peak,omega_peak_err,frequencies,forks")
    for slip, forks in sorted(data.items()):
        omegas = sorted(set.intersection(*(set(row) for row in forks.values())))  # at every fork
        y = np.array([[row[w] for w in omegas] for row in forks.values()])
        u = np.log(omegas)
        best = vertex(u, y.mean(axis=0), args.half)
        resampled = [vertex(u, y[rng.integers(0, len(y), len(y))].mean(axis=0), args.half) for _ in range(400)]
        print(f"{slip},{best:.5g},{np.nanstd(resampled, ddof=1):.3g},{len(omegas)},{len(y)}")


if __name__ == "__main__":
    main()
