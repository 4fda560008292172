// The trajectory and replica subcommands (run, slips, info, series, fork,
// relax, export, profile; sweep is in jobs/sweep.hpp, table, status,
// resonance and spectra in jobs/reduce.hpp). Each returns the process exit
// code of jobs/exit_codes.hpp.
#pragma once
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "jobs/exit_codes.hpp"

namespace slipfork {

struct RunOptions {
  std::string config_path;
  std::vector<std::string> overrides;
  double until = 0;
  std::string out;
  std::optional<double> snapshot_every;  // time units
  std::optional<std::int64_t> series_every;  // steps
  // A LAMMPS data file to start a new trajectory from (jobs/driver.hpp).
  std::string from_data{};
  // Gather the file's segments into it at the end (one file); off only to
  // look at the segments themselves (tests).
  bool compact = true;
};
int run_command(const RunOptions& options);

int slips_command(const std::string& path, std::optional<double> threshold, std::ostream& out);
int info_command(const std::string& path, std::ostream& out);
// The time series as CSV: step,t,X,Z,V_x,X_a,sigma,W,kinetic_energy,Z_bottom.
int series_command(const std::string& path, std::ostream& out);

struct ForkOptions {
  std::string path;
  double at = 0;
  std::string kind, shape = "train";
  std::optional<double> omega, pulses;
  double alpha = 0;
  double tau = 10;
  std::string replicas = "batched";  // or solo
  std::string plates = "both";       // or top: the plates a pressure pulse pushes (loaded bottom)
  // Optional frames of the perturbed replica: every `frames_every` steps
  // (of the replica's dt / k) from the fork, as PREFIX_NNNNNN.vtp (+ .pvd)
  // or .xyz. Side output only: the CSV is computed exactly as without it.
  std::optional<std::int64_t> frames_every;
  std::string frames;                // PREFIX
  std::string frames_format = "vtk";  // vtk or xyz
};
// CSV z,dx,response: one row per layer, then `top` (the plate's Delta X) and
// `dz_top` (its Delta Z).
int fork_command(const ForkOptions& options, std::ostream& out);

struct RelaxOptions {
  std::string path;
  double at = 0;
  double window = 20;
  std::int64_t every = 10;
};
// CSV lag,C.
int relax_command(const RelaxOptions& options, std::ostream& out);

// One snapshot (--at T, -o FILE) or every snapshot with T1 <= t <= T2
// (--from T1 --to T2, -o PREFIX: PREFIX_000000.EXT, ... and, for vtk,
// PREFIX.pvd). Formats: lammps-data, xyz (extended XYZ), vtk (.vtp).
struct ExportOptions {
  std::string path;
  std::optional<double> at, from, to;
  std::string format;
  std::string out;
};
int export_command(const ExportOptions& options);

// The z-density profile at time T (a snapshot, or between snapshots the
// replayed fork state): CSV z,density, one row per bin of width `bin` (grain
// diameters) from the bottom plate up to the top plate W; z the bin's centre,
// density the grain centres in the bin over Lx Ly bin.
struct ProfileOptions {
  std::string path;
  double at = 0;
  double bin = 0.05;
};
int profile_command(const ProfileOptions& options, std::ostream& out);

}  // namespace slipfork
