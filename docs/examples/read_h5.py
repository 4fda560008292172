#!/usr/bin/python3
"""Read slipfork's HDF5 files with h5py (Debian: apt-get install python3-h5py python3-numpy).

    /usr/bin/python3 docs/examples/read_h5.py traj.h5 [results.h5]

The layout, as the C++ writers make it (storage/trajectory_file.cpp, storage/snapshot.cpp,
storage/results_file.cpp):

trajectory (root attribute format = "slipfork-trajectory", format_version = 2; 1 is read too)
  traj.h5 holds the newest snapshot and the series rows since the previous one; every older
  snapshot is in its own segment file traj.h5.seg/step_NNNNNNNNNNNN.h5 (a former traj.h5, same
  layout), with the rows since the snapshot before it. The committed segments are those whose
  step is below traj.h5's snapshot and whose attribute trajectory_id equals traj.h5's (or whose
  name is traj.h5's attribute base_segment: a whole version-1 file, several snapshots);
  read_trajectory below gathers them. A version-1 file is one file holding everything.
  attributes  config (the full configuration as TOML), snapshot_every, series_every (steps),
              code_version, trajectory_id, base_segment; from_data, from_data_size,
              from_data_fnv1a when it was started with `slipfork run --from-data FILE`
  /series     step (int64), t, X, Z, V_x, X_a, sigma, W, kinetic_energy: one row every
              series_every steps, t = step * dt; attribute checksum (FNV-1a over the rows)
  /scene      grain_radius, grain_mass, bottom_x/y/z, top_offset_x/y; attributes plate_radius,
              top_mass
  /snapshots/step_NNNNNNNNNNNN
              grain arrays x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, image_x,
              image_y, ...; plate = [X, Z, V_X, V_Z, F_X, F_Z, X_a(0), build_X, build_Z];
              attributes step, checksum
results (root attribute format = "slipfork-results", format_version = 4; 1 to 3 are read too)
  results.h5 holds the rows of the newest write (and the whole /slips and /failed); the rows
  of every earlier write are in results.h5.seg/NNNNNNNNNNNN.h5 (a former results.h5, same
  layout), numbered by write: the committed ones are numbered below results.h5's write_index
  and carry its results_id (or are named by its base_segment: a whole version-1/2 file);
  read_results below gathers them.
  attributes  job (the job file's text), job_origin, dt, write_index, results_id
  /results    one row per perturbed replica: trajectory, slip, fork_step, t (fork time), kind,
              shape, alpha, omega, tau, k, dx_top, dz_top, response, norm, layer_count
  /layers     z, dx: the layer profiles of the rows, layer_count values per row, in row order
  /relaxations trajectory, slip, fork_step, t, window, every, lag_count; lag, C flattened likewise
  /slips      trajectory, index, t_start, t_end, size, window_start
  /trajectories  seed, dt, and the strings variant and file (stored as /failed's messages):
              entry n describes the rows whose trajectory is n (a campaign's variant x seed;
              one entry otherwise). Files before format 4 have no trajectory columns: one
              trajectory, 0
  /failed     trajectory, slip, fork_step; attribute messages (the messages concatenated) and dataset
              messages_length (their lengths: any text, newlines included)
  /provenance attribute computed_by and dataset computed_by_length: the strings "slipfork
              VERSION on HOST"; /results/provenance and /relaxations/provenance index them per
              row (-1: not recorded)
"""
import os
import re
import sys

import h5py
import numpy as np

SERIES = ["step", "t", "X", "Z", "V_x", "X_a", "sigma", "W", "kinetic_energy"]
KINDS = ["P+", "P-", "sigma+", "sigma-"]  # /results/kind: 0 1 2 3
SHAPES = ["train", "single", "sine"]      # /results/shape: 0 1 2


def text(attribute):
    """String attributes are fixed-length C strings: h5py returns bytes."""
    return attribute.decode() if isinstance(attribute, bytes) else str(attribute)


def parts(path, f):
    """The committed files of the trajectory, oldest first, traj.h5 itself last."""
    own = sorted(int(n[5:]) for n in f["snapshots"].keys())
    ident = f.attrs.get("trajectory_id", 0)
    base = text(f.attrs["base_segment"]) if "base_segment" in f.attrs else ""
    names = os.listdir(path + ".seg") if os.path.isdir(path + ".seg") else []
    out = []
    for name in sorted(n for n in names if re.fullmatch(r"step_[0-9]{12}\.h5", n)):
        if int(name[5:17]) >= own[0]:
            continue  # not committed (a write killed before its rename)
        seg = h5py.File(os.path.join(path + ".seg", name), "r")
        if name != base and seg.attrs.get("trajectory_id", 0) != ident:
            seg.close()
            continue  # another trajectory's
        out.append(seg)
    return out + [f]


def read_trajectory(path):
    with h5py.File(path, "r") as main:
        files = parts(path, main)
        f = main
        assert text(f.attrs["format"]) == "slipfork-trajectory", path + ": not a slipfork trajectory"
        print("configuration:")
        print(text(f.attrs["config"]).rstrip())
        if "from_data" in f.attrs:
            print("from data file: %s (%d bytes, FNV-1a %016x)"
                  % (text(f.attrs["from_data"]), f.attrs["from_data_size"], f.attrs["from_data_fnv1a"]))
        series = {name: [] for name in SERIES}
        snapshots = {}  # name -> group
        for part in files:
            step = part["series"]["step"][()]
            keep = step > (series["step"][-1][-1] if series["step"] and len(series["step"][-1]) else -1)
            for name in SERIES:
                series[name].append(part["series"][name][()][keep])
            for name in part["snapshots"].keys():
                snapshots[name] = part["snapshots"][name]
        series = {name: np.concatenate(series[name]) for name in SERIES}
        for name in SERIES:
            print("series %s: %d values" % (name, len(series[name])))
        print("mean W: %.17g" % np.mean(series["W"]))
        names = sorted(snapshots)  # zero-padded step numbers: sorted by time
        steps = [int(snapshots[n].attrs["step"]) for n in names]
        dt = series["t"][1] / series["step"][1] if len(series["t"]) > 1 else float("nan")
        print("snapshots: %d" % len(names))
        for name, step in zip(names, steps):
            print("  %s t = %.10g" % (name, step * dt))
        last = snapshots[names[-1]]
        positions = np.stack([last["x"][()], last["y"][()], last["z"][()]], axis=1)
        print("last snapshot grain positions shape: %d %d" % positions.shape)
        print("last snapshot plate X: %.17g" % last["plate"][0])
        for part in files[:-1]:
            part.close()


def results_parts(path, f):
    """The committed files of a results file, oldest first, results.h5 itself last."""
    index = int(f.attrs.get("write_index", 0))
    ident = f.attrs.get("results_id", 0)
    base = text(f.attrs["base_segment"]) if "base_segment" in f.attrs else ""
    names = os.listdir(path + ".seg") if os.path.isdir(path + ".seg") else []
    out = []
    for name in sorted(n for n in names if re.fullmatch(r"[0-9]{12}\.h5", n)):
        if int(name[:12]) >= index:
            continue  # not committed
        seg = h5py.File(os.path.join(path + ".seg", name), "r")
        if name != base and seg.attrs.get("results_id", 0) != ident:
            seg.close()
            continue
        out.append(seg)
    return out + [f]


def read_results(path):
    with h5py.File(path, "r") as f:
        assert text(f.attrs["format"]) == "slipfork-results", path + ": not slipfork results"
        files = results_parts(path, f)
        print("replicas: %d" % sum(len(p["results"]["slip"]) for p in files))
        with_rows = [p["results"] for p in files if len(p["results"]["slip"])]
        if with_rows:
            r = with_rows[0]
            kind = int(r["kind"][0])
            print("first row: slip %d, fork time %.17g, kind %s, shape %s, omega %.17g, response %.17g"
                  % (r["slip"][0], r["t"][0], KINDS[kind], SHAPES[int(r["shape"][0])], r["omega"][0],
                     r["response"][0]))
        relaxations = sum(len(p["relaxations"]["slip"]) for p in files if "relaxations" in p)
        print("slips: %d, relaxation replicas: %d, failed tasks: %d"
              % (len(f["slips"]["index"]), relaxations, len(f["failed"]["slip"])))
        for part in files[:-1]:
            part.close()


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__.split("\n\n")[1])
    read_trajectory(sys.argv[1])
    if len(sys.argv) == 3:
        read_results(sys.argv[2])
