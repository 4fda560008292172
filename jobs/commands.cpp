#include "jobs/commands.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "analysis/profile.hpp"
#include "analysis/slips.hpp"
#include "storage/lammps_export.hpp"
#include "storage/lammps_import.hpp"
#include "engine/prepare.hpp"
#include "storage/snapshot.hpp"
#include "engine/steps.hpp"
#include "storage/trajectory_file.hpp"
#include "storage/viewer_export.hpp"
#include "jobs/choices.hpp"
#include "jobs/driver.hpp"
#include "jobs/progress.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"

namespace slipfork {
namespace {

// A CSV of two columns: the header line, then a[k], b[k] in `format`.
void write_two_columns(std::ostream& out, const char* header, const char* format, const std::vector<double>& a,
                       const std::vector<double>& b) {
  out << header << "\n";
  char line[96];
  for (std::size_t k = 0; k < a.size(); ++k) {
    std::snprintf(line, sizeof line, format, a[k], b[k]);
    out << line;
  }
}

bool file_exists(const std::string& path) {
  std::error_code ignored;
  return std::filesystem::exists(path, ignored);
}

}  // namespace

int run_command(const RunOptions& options) {
  if (!(options.until > 0)) throw InputError("--until must be > 0");
  const bool from_data = !options.from_data.empty();
  if (from_data && file_exists(options.out))
    throw InputError(options.out + " exists: --from-data starts a new trajectory (it would not be a resume); write to a new "
                     "--out, or resume " + options.out + " without --from-data");
  std::optional<Config> asked;
  if (!options.config_path.empty() || !options.overrides.empty() || from_data)
    asked = load_config(options.config_path, options.overrides, "--set");
  else if (!file_exists(options.out))
    asked = load_config("", {});
  // the step grid is the configuration's: check --until before any file is made
  if (asked) whole_steps(options.until, asked->run.dt, "--until");
  DriverOptions driver_options{options.out, asked, options.snapshot_every, options.series_every, options.from_data, {}};
  if (from_data) driver_options.given_keys = given_keys(options.config_path, options.overrides);
  TrajectoryDriver driver(driver_options);
  Engine& engine = driver.engine();
  const Config& config = driver.config();
  const std::int64_t target = whole_steps(options.until, config.run.dt, "--until");
  if (engine.step_count() >= target) {
    std::fprintf(stderr, "%s already reaches t = %g (asked for %g): nothing to do\n", options.out.c_str(),
                 engine.time(), options.until);
    return 0;
  }
  Progress progress("run", engine.time(), static_cast<double>(target) * config.run.dt, engine.step_count());
  try {
    while (engine.step_count() < target) {
      driver.advance(target);
      // the clock read every 64th step only: a progress line needs no finer one
      if (engine.step_count() % 64 == 0) progress.update(engine.time(), engine.step_count());
    }
  } catch (const SimulationError& e) {
    std::fprintf(stderr, "\nslipfork run: stopped: %s\n%s keeps its last good snapshot, step %lld (t = %g)\n",
                 e.what(), options.out.c_str(), static_cast<long long>(driver.last_snapshot_step()),
                 static_cast<double>(driver.last_snapshot_step()) * config.run.dt);
    return kExitUnphysical;
  }
  progress.finish(engine.time(), engine.step_count());
  if (options.compact) TrajectoryFile::compact(options.out);  // a finished run is one file
  std::fprintf(stderr, "reached t = %g; %s\n", engine.time(), options.out.c_str());
  return 0;
}

int slips_command(const std::string& path, std::optional<double> threshold, std::ostream& out) {
  TrajectoryFile file(path);
  const double v = threshold.value_or(file.header().config.slips.threshold);
  if (!(v > 0)) throw InputError("--threshold must be > 0");
  const Series s = file.series();
  char line[128];
  out << "t_start,t_end,size\n";
  for (const Slip& slip : detect_slips(s.t, s.V_x, s.X, v)) {
    std::snprintf(line, sizeof line, "%.10g,%.10g,%.10g\n", slip.t_start, slip.t_end, slip.size);
    out << line;
  }
  return 0;
}

int info_command(const std::string& path, std::ostream& out) {
  TrajectoryFile file(path);
  const auto& h = file.header();
  const double dt = h.config.run.dt;
  const Series s = file.series();
  out << "file: " << path << "\n"
      << "format: " << kTrajectoryFormat << " version " << h.format_version << "\n"
      << "code version: " << h.code_version << "\n";
  if (s.size() > 0) out << "time range: " << s.t.front() << " .. " << s.t.back() << " (" << s.size() << " series rows, every " << h.series_every << " steps)\n";
  const auto steps = file.snapshot_steps();
  out << "snapshots: " << steps.size() << " (every " << static_cast<double>(h.snapshot_every) * dt << " time units)\n";
  out << "snapshot times:";
  for (const auto step : steps) out << " " << static_cast<double>(step) * dt;
  out << "\n\nconfiguration:\n" << h.config_text;
  return 0;
}

int series_command(const std::string& path, std::ostream& out) {
  const Series s = TrajectoryFile(path).series();
  out << "step,t,X,Z,V_x,X_a,sigma,W,kinetic_energy,Z_bottom\n";
  char line[512];
  for (std::size_t k = 0; k < s.size(); ++k) {
    std::snprintf(line, sizeof line, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                  static_cast<long long>(s.step[k]), s.t[k], s.X[k], s.Z[k], s.V_x[k], s.X_a[k], s.sigma[k], s.W[k],
                  s.kinetic_energy[k], s.Z_bottom[k]);
    out << line;
  }
  return 0;
}

namespace {

void print_fork(const ForkPoint& fork) {
  std::fprintf(stderr, "fork at t = %g (step %lld): %s; sigma(t)/P0 = %.6g, X_a(t) = %.10g\n", fork.time,
               static_cast<long long>(fork.step),
               fork.replayed_steps == 0 ? "from its snapshot"
                                        : ("replayed " + std::to_string(fork.replayed_steps) + " steps from the snapshot before").c_str(),
               fork.sigma / fork.config.load.p0, fork.anchor);
}

}  // namespace

int fork_command(const ForkOptions& o, std::ostream& out) {
  Perturbation p;
  p.kind = parse_kind(o.kind, "--kind");
  p.shape = parse_shape(o.shape, "--shape");
  if (o.omega.has_value() == o.pulses.has_value()) throw InputError("give exactly one of --omega and --pulses");
  if (!(o.tau > 0)) throw InputError("--tau must be > 0");
  if (o.pulses && !(*o.pulses > 0)) throw InputError("--pulses must be > 0");
  p.tau = o.tau;
  p.omega = o.omega ? *o.omega : omega_of_pulses(*o.pulses, o.tau);
  if (!(p.omega > 0)) throw InputError("--omega must be > 0");
  if (!(o.alpha >= 0)) throw InputError("--alpha must be >= 0");
  p.alpha = o.alpha;
  p.plates = parse_plates(o.plates, "--plates");
  check_amplitude(p, "--alpha");
  // Frames: checked (and the prefix probed) before any work is done.
  std::optional<FrameSequence> frames;
  if (o.frames_every || !o.frames.empty()) {
    if (!o.frames_every) throw InputError("--frames needs --frames-every K (steps between frames)");
    if (o.frames.empty()) throw InputError("--frames-every needs --frames PREFIX (where the frames go)");
    if (*o.frames_every < 1) throw InputError("--frames-every must be >= 1 step");
    const ViewerFormat format = parse_viewer_format(o.frames_format, "--frames-format");
    if (format == ViewerFormat::LammpsData)
      throw InputError("--frames-format '" + o.frames_format + "': expected vtk or xyz");
    frames.emplace(o.frames, format);
  } else if (o.frames_format != "vtk" && o.frames_format != "xyz") {
    throw InputError("--frames-format '" + o.frames_format + "': expected vtk or xyz");
  }
  const ReplicaMode mode = parse_replica_mode(o.replicas, "--replicas");
  const ForkPoint fork = fork_at(TrajectoryFile(o.path), o.at, "--at");
  // the replica runs at dt / k: tau must be whole steps of it (run_replica's check, named by the flag)
  whole_steps(p.tau, fork.config.run.dt / static_cast<double>(step_divisor(p.omega, fork.config.run.dt)), "--tau");
  print_fork(fork);
  ReferenceCache cache;
  const Response r = respond_all(fork, {p}, cache, mode).front();
  std::fprintf(stderr, "%s %s, omega = %.6g (n = %.4g pulses over tau = %g), alpha = %g; step dt/%lld\n",
               kind_name(p.kind).c_str(), shape_name(p.shape).c_str(), p.omega, p.omega * p.tau / (2 * std::numbers::pi), p.tau,
               p.alpha, static_cast<long long>(r.k));
  if (frames) {
    // A second run of the perturbed replica, built exactly as run_replica
    // builds it (replica_engine, whole_steps, install_pulse when alpha != 0,
    // plain steps), that only writes frames: the response above never sees
    // it, so the CSV is the same bytes with and without --frames. Frames at
    // replica steps 0, K, 2K, ... <= tau / (dt / k).
    Engine engine = replica_engine(fork, r.k);
    const std::int64_t steps = whole_steps(p.tau, engine.dt(), "--tau");
    if (p.alpha != 0.0) install_pulse(engine, fork, p);
    const std::int64_t every = *o.frames_every;
    frames->write(engine);
    for (std::int64_t done = every; done <= steps; done += every) {
      engine.run_steps(every);
      frames->write(engine);
    }
    frames->finish();
    std::fprintf(stderr, "wrote %zu frames (every %lld steps of dt/%lld) to %s_*%s\n", frames->frames(),
                 static_cast<long long>(every), static_cast<long long>(r.k), o.frames.c_str(),
                 o.frames_format == "xyz" ? ".xyz" : ".vtp (+ .pvd)");
  }
  char line[128];
  out << "z,dx,response\n";
  // alpha = 0 (or sigma(t) = 0 for sigma kinds) has no normalised response: left empty
  auto row = [&](const std::string& z, double dx) {
    char response[32] = "";
    if (r.normalisation != 0) std::snprintf(response, sizeof response, "%.10g", dx / r.normalisation);
    std::snprintf(line, sizeof line, "%s,%.10g,%s\n", z.c_str(), dx, response);
    out << line;
  };
  for (const auto& layer : r.layers) row(std::to_string(layer.layer), layer.dx);
  row("top", r.dX);
  row("dz_top", r.dZ);
  return 0;
}

int relax_command(const RelaxOptions& o, std::ostream& out) {
  if (!(o.window > 0)) throw InputError("--window must be > 0");
  if (o.every < 1) throw InputError("--every must be >= 1 step");
  const ForkPoint fork = fork_at(TrajectoryFile(o.path), o.at, "--at");
  whole_steps(o.window, fork.config.run.dt, "--window");  // relax's own check, named by the flag
  print_fork(fork);
  const Relaxation r = relax(fork, o.window, o.every);
  write_two_columns(out, "lag,C", "%.10g,%.10g\n", r.lag, r.C);
  return 0;
}

namespace {

// The engine holding the snapshot at `step` (InputError when it is damaged).
Engine snapshot_engine(const TrajectoryFile& file, const std::string& path, const SceneGeometry& geometry,
                       std::int64_t step) {
  const Config& config = file.header().config;
  DynamicState state;
  try {
    state = file.snapshot(step);
  } catch (const DamagedSnapshot& e) {
    std::ostringstream msg;
    msg << path << ": snapshot at t = " << static_cast<double>(step) * config.run.dt << " is damaged (" << e.what() << ")";
    throw InputError(msg.str());
  }
  Engine engine(config, geometry);
  engine.restore(state);
  return engine;
}

std::string snapshot_times(const std::vector<std::int64_t>& steps, double dt) {
  std::ostringstream msg;
  msg << "(snapshot times:";
  for (const auto s : steps) msg << " " << static_cast<double>(s) * dt;
  msg << ")";
  return msg.str();
}

}  // namespace

int export_command(const ExportOptions& options) {
  const ViewerFormat format = parse_viewer_format(options.format, "--format");
  const bool range = options.from.has_value() || options.to.has_value();
  if (options.at && range) throw InputError("--at and --from/--to exclude each other: give one snapshot time or a range");
  if (!options.at && !range) throw InputError("give --at T (one snapshot) or --from T1 --to T2 (a range)");
  if (range && !(options.from && options.to)) throw InputError(options.from ? "--from needs --to" : "--to needs --from");
  if (range && !(*options.from <= *options.to)) throw InputError("--from must be <= --to");
  TrajectoryFile file(options.path);
  const Config& config = file.header().config;
  const double dt = config.run.dt;
  const auto steps = file.snapshot_steps();
  SceneGeometry geometry;
  try {
    geometry = file.geometry();
  } catch (const DamagedSnapshot& e) {
    throw InputError(options.path + ": the scene geometry is damaged (" + e.what() + ")");
  }

  if (options.at) {
    const std::int64_t step = whole_steps(*options.at, dt, "--at");
    if (!std::binary_search(steps.begin(), steps.end(), step)) {
      std::ostringstream msg;
      msg << options.path << ": no snapshot at t = " << *options.at << " " << snapshot_times(steps, dt);
      throw InputError(msg.str());
    }
    const Engine engine = snapshot_engine(file, options.path, geometry, step);
    write_viewer_file(engine, format, options.out);
    return 0;
  }

  // Every snapshot time in [T1, T2], to a rounding of the step grid.
  const double slack = 1e-9 * dt;
  std::vector<std::int64_t> selected;
  for (const auto s : steps) {
    const double t = static_cast<double>(s) * dt;
    if (t >= *options.from - slack && t <= *options.to + slack) selected.push_back(s);
  }
  if (selected.empty()) {
    std::ostringstream msg;
    msg << options.path << ": no snapshot in [" << *options.from << ", " << *options.to << "] " << snapshot_times(steps, dt);
    throw InputError(msg.str());
  }
  FrameSequence frames(options.out, format);
  for (const auto s : selected) frames.write(snapshot_engine(file, options.path, geometry, s));
  frames.finish();
  std::fprintf(stderr, "wrote %zu frames, t = %g ... %g: %s ... %s%s\n", frames.frames(),
               static_cast<double>(selected.front()) * dt, static_cast<double>(selected.back()) * dt,
               frames.frame_path(0).c_str(), frames.frame_path(frames.frames() - 1).c_str(),
               format == ViewerFormat::Vtk ? (" and " + frames.pvd_path()).c_str() : "");
  return 0;
}

int profile_command(const ProfileOptions& o, std::ostream& out) {
  if (!(o.bin > 0) || !std::isfinite(o.bin))
    throw InputError("--bin must be > 0: the bin width in grain diameters (default 0.05)");
  const ForkPoint fork = fork_at(TrajectoryFile(o.path), o.at, "--at");
  print_fork(fork);
  const Engine engine = replica_engine(fork, 1);
  std::vector<double> heights, x_unwrapped;
  grain_columns(engine, heights, x_unwrapped);
  const double width = engine.width();
  constexpr std::size_t max_bins = 10'000'000;
  if (width / o.bin > static_cast<double>(max_bins)) {
    std::ostringstream msg;
    msg << "--bin " << o.bin << " is too small: W = " << width << " would need more than " << max_bins
        << " bins (expected a width of at least " << width / static_cast<double>(max_bins) << ")";
    throw InputError(msg.str());
  }
  const DensityProfile p =
      density_profile(heights, width, fork.config.box.lx * fork.config.box.ly, o.bin, max_bins);
  if (p.outside > 0)
    std::fprintf(stderr, "warning: %zu grain centres lie outside [0, W = %g) and are in no bin\n", p.outside, width);
  write_two_columns(out, "z,density", "%.10g,%.17g\n", p.z, p.density);
  return 0;
}

}  // namespace slipfork
