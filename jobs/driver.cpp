#include "jobs/driver.hpp"

#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "storage/hdf5_util.hpp"
#include "storage/write_layer.hpp"
#include "storage/lammps_import.hpp"
#include "engine/prepare.hpp"

namespace slipfork {
namespace {

void print_stability(const Config& config, bool quiet = false) {
  const auto s = stability(config);
  if (!quiet)
    std::fprintf(stderr, "dt = %g: contact time t_c = %.4g = %.1f dt; explicit stability limit dt < %.4g\n",
                 config.run.dt, s.contact_time, s.contact_time / config.run.dt, s.dt_limit);
  if (config.run.dt >= s.dt_limit) {
    std::ostringstream msg;
    msg << "key 'run.dt' = " << config.run.dt << " is above the explicit stability limit " << s.dt_limit
        << " (2 / omega_max for contact.kn = " << config.contact.kn << "): expected a smaller dt";
    throw InputError(msg.str());
  }
  // bench/run_stress.sh: a packing is stiffer than one pair; from 0.6 of the
  // pair limit the preparation stops settling and driven runs heat up
  if (!quiet && config.run.dt > 0.5 * s.dt_limit)
    std::fprintf(stderr, "warning: run.dt = %g is above half the stability limit (%.4g): a packing misbehaves from "
                         "about 0.6 of it; expected dt <= %.4g\n",
                 config.run.dt, s.dt_limit, 0.5 * s.dt_limit);
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// The header of an existing file, when made with the configuration asked for.
const TrajectoryHeader& checked_header(const TrajectoryFile& file, const std::string& path, const std::optional<Config>& asked) {
  const TrajectoryHeader& header = file.header();
  if (asked) {
    const auto differ = differing_keys(*asked, header.config);
    if (!differ.empty())
      throw InputError(path + " exists and was made with another configuration (keys " + join(differ) +
                       "); resume it with the same configuration, or write to a new file");
  }
  return header;
}

}  // namespace

std::optional<TrajectoryProgress> trajectory_progress(const std::string& path, const std::optional<Config>& asked) {
  std::error_code ignored;
  if (!std::filesystem::exists(path, ignored)) return std::nullopt;
  const TrajectoryFile file(path);
  const TrajectoryHeader& header = checked_header(file, path, asked);
  TrajectoryProgress out{header.config, 0, file.series(), header.snapshot_every};
  out.step = file.latest_intact_snapshot(std::numeric_limits<std::int64_t>::max()).step;
  out.history.keep_until(out.step);
  return out;
}

TrajectoryDriver::TrajectoryDriver(const DriverOptions& options) : path_(options.path), lock_(options.path) {
  if (options.snapshot_every && !(*options.snapshot_every > 0)) throw InputError("--snapshot-every must be > 0");
  if (options.series_every && *options.series_every < 1) throw InputError("--series-every must be >= 1 step");
  struct stat st {};
  resumed_ = ::stat(path_.c_str(), &st) == 0;
  if (resumed_ && !options.from_data.empty())
    throw InputError(path_ + " exists: --from-data starts a new trajectory (it would not be a resume); write to a new --out, "
                     "or resume " + path_ + " without --from-data");
  if (resumed_) {
    TrajectoryFile file(path_);
    const TrajectoryHeader& header = checked_header(file, path_, options.config);
    config_ = header.config;
    print_stability(config_, options.quiet);
    engine_.emplace(config_, file.intact_geometry());
    engine_->restore(file.latest_intact_snapshot(std::numeric_limits<std::int64_t>::max()));
    history_ = file.series();
    history_.keep_until(engine_->step_count());
    series_every_ = options.series_every.value_or(header.series_every);
    snapshot_every_ = options.snapshot_every ? std::max<std::int64_t>(1, std::llround(*options.snapshot_every / config_.run.dt))
                                             : header.snapshot_every;
  } else if (!options.from_data.empty()) {
    const LammpsData data = read_lammps_data(options.from_data);
    config_ = config_for_data(data, options.config.value_or(load_config("", {})), options.given_keys);
    print_stability(config_);
    series_every_ = options.series_every.value_or(20);
    snapshot_every_ = std::max<std::int64_t>(1, std::llround(options.snapshot_every.value_or(50.0) / config_.run.dt));
    engine_.emplace(engine_from_data(data, config_));
    std::fprintf(stderr, "from %s: %lld grains, %d + %d plate spheres, W = %.4f; t = 0 is the file's state\n",
                 options.from_data.c_str(), static_cast<long long>(config_.grains.n), engine_->particles().n_bottom,
                 engine_->particles().n_top, engine_->width());
    const TrajectoryHeader header{config_, to_toml(config_), kTrajectoryFormatVersion, code_version(), snapshot_every_,
                                  series_every_};
    history_.record(*engine_);
    // Made under another name, marked, then renamed: traj.h5 never exists
    // without its from_data record.
    const std::string fresh = path_ + ".new";
    try {
      TrajectoryFile::create(fresh, header, engine_->geometry(), history_, engine_->capture());
      h5::write_atomically(fresh, true, [&](hid_t file) {
        h5::write_string_attribute(file, "from_data", options.from_data);
        h5::write_attribute<std::int64_t>(file, "from_data_size", static_cast<std::int64_t>(data.size));
        h5::write_attribute<std::uint64_t>(file, "from_data_fnv1a", data.fnv1a);
      });
      std::error_code ignored;
      std::filesystem::remove_all(path_ + ".seg", ignored);  // another trajectory's segments
      if (io::rename(fresh, path_) != 0)
        throw IoError(path_ + ": cannot be written (" + h5::failure_cause(errno, path_) + "); it keeps its last complete version");
      h5::sync_directory_of(path_);
    } catch (...) {
      std::remove(fresh.c_str());
      throw;
    }
  } else {
    config_ = options.config.value_or(load_config("", {}));
    print_stability(config_);
    series_every_ = options.series_every.value_or(20);
    snapshot_every_ = std::max<std::int64_t>(1, std::llround(options.snapshot_every.value_or(50.0) / config_.run.dt));
    // Preparation comes first: a failure there leaves no file behind.
    std::fprintf(stderr, "preparing %lld grains (seed %lld)...\n", static_cast<long long>(config_.grains.n),
                 static_cast<long long>(config_.seed));
    auto last = std::chrono::steady_clock::now();
    engine_.emplace(prepare(config_, [&last](double t, double ke) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::seconds(5)) return;
      last = now;
      std::fprintf(stderr, "  compression t = %.0f, kinetic energy per grain %.3g\n", t, ke);
    }));
    std::fprintf(stderr, "prepared: W = %.4f\n", engine_->width());
    const TrajectoryHeader header{config_, to_toml(config_), kTrajectoryFormatVersion, code_version(), snapshot_every_,
                                  series_every_};
    history_.record(*engine_);
    TrajectoryFile::create(path_, header, engine_->geometry(), history_, engine_->capture());
  }
  last_snapshot_ = engine_->step_count();
}

std::optional<SeriesSample> TrajectoryDriver::advance(std::int64_t target) {
  Engine& e = *engine_;
  e.step();
  const std::int64_t step = e.step_count();
  std::optional<SeriesSample> sample;
  if (step % series_every_ == 0) {
    rows_.record(e);
    sample = SeriesSample{e.time(), e.plate().VX, e.plate().X};
  }
  if (step % snapshot_every_ == 0 || step == target) snapshot_now();
  return sample;
}

void TrajectoryDriver::snapshot_now() {
  if (engine_->step_count() == last_snapshot_) return;
  TrajectoryFile::append(path_, last_snapshot_, rows_, engine_->capture());
  rows_.clear();
  last_snapshot_ = engine_->step_count();
}

}  // namespace slipfork
