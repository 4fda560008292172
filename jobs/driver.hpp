// The master's driven trajectory: prepares traj.h5 or resumes it from its
// newest intact snapshot, steps it, records the series and writes snapshots.
// `slipfork run` and `slipfork sweep` both drive through it.
#pragma once
#include <cstdint>
#include <optional>
#include <set>
#include <string>

#include "engine/engine.hpp"
#include "engine/steps.hpp"
#include "storage/trajectory_file.hpp"
#include "jobs/file_lock.hpp"

namespace slipfork {

struct DriverOptions {
  std::string path;
  // The configuration asked for; a resumed file must have been made with it
  // (InputError naming the differing keys). None: the file's own, or the
  // defaults for a new file.
  std::optional<Config> config;
  std::optional<double> snapshot_every;      // time units (default 50)
  std::optional<std::int64_t> series_every;  // steps (default 20)
  // A LAMMPS data file (storage/lammps_import.hpp): the new trajectory starts
  // from its state at t = 0 instead of the preparation; `path` must not exist
  // (InputError: it would not be a resume). grains.n, plates.diameter and
  // plates.sphere_mass come from the file; `given_keys` (the keys set by
  // --config/--set) among them must agree with it. The file records where it
  // came from in root attributes: `from_data` (the data file's path as
  // given), `from_data_size` (int64, bytes) and `from_data_fnv1a` (uint64,
  // FNV-1a 64 over its bytes).
  std::string from_data{};
  std::set<std::string> given_keys{};
  bool quiet = false;  // no word on stderr about the time step (a drive task resumed)
};

// Where a trajectory file stands, read without driving it: the
// configuration it was made with (InputError naming the differing keys when
// it is not `asked`), its newest intact snapshot's step, and its series up to
// that step. None when the file does not exist.
struct TrajectoryProgress {
  Config config;
  std::int64_t step = 0;
  Series history;
  std::int64_t snapshot_every = 0;  // steps, as the file was made
};
std::optional<TrajectoryProgress> trajectory_progress(const std::string& path, const std::optional<Config>& asked);

struct SeriesSample {
  double t, V_x, X;
};

class TrajectoryDriver {
 public:
  explicit TrajectoryDriver(const DriverOptions& options);

  Engine& engine() { return *engine_; }
  const Engine& engine() const { return *engine_; }
  const Config& config() const { return config_; }
  bool resumed() const { return resumed_; }
  // The series stored in the file up to the step driving starts from.
  const Series& history() const { return history_; }
  std::int64_t last_snapshot_step() const { return last_snapshot_; }
  std::int64_t series_every() const { return series_every_; }

  // One step towards `target` (a snapshot is written on the snapshot grid
  // and at the target); returns the series row recorded at this step, if any.
  std::optional<SeriesSample> advance(std::int64_t target);
  // Writes a snapshot at the current step now (off the grid: forks just
  // before the current step then replay from it). Changes no dynamics.
  void snapshot_now();

 private:
  std::string path_;
  FileLock lock_;
  Config config_;
  std::optional<Engine> engine_;
  Series history_, rows_;
  std::int64_t snapshot_every_ = 0, series_every_ = 0, last_snapshot_ = 0;
  bool resumed_ = false;
};


}  // namespace slipfork
