#include "jobs/commands.hpp"

#include <sys/stat.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "analysis/slips.hpp"
#include "engine/lammps_export.hpp"
#include "engine/prepare.hpp"
#include "engine/snapshot.hpp"
#include "engine/trajectory_file.hpp"
#include "jobs/progress.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"

namespace slipfork {
namespace {

bool file_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// Whole steps from a time; refuses a time that is not a multiple of dt.
std::int64_t steps_of(double time, double dt, const std::string& what) {
  const double steps = time / dt;
  const auto rounded = std::llround(steps);
  if (std::fabs(steps - static_cast<double>(rounded)) > 1e-6 * std::max(1.0, std::fabs(steps)))
    throw InputError(what + " = " + std::to_string(time) + " is not a whole number of steps of dt = " +
                     std::to_string(dt));
  return rounded;
}

void print_stability(const Config& config) {
  const auto s = stability(config);
  std::fprintf(stderr, "dt = %g: contact time t_c = %.4g = %.1f dt; explicit stability limit dt < %.4g\n",
               config.run.dt, s.contact_time, s.contact_time / config.run.dt, s.dt_limit);
  if (config.run.dt >= s.dt_limit) {
    std::ostringstream msg;
    msg << "key 'run.dt' = " << config.run.dt << " is above the explicit stability limit " << s.dt_limit
        << " (2 / omega_max for contact.kn = " << config.contact.kn << "): expected a smaller dt";
    throw InputError(msg.str());
  }
}

// The engine at the newest intact snapshot of an existing trajectory.
struct Resumed {
  Config config;
  Engine engine;
  TrajectoryHeader header;
};

Resumed resume(const RunOptions& options) {
  TrajectoryFile file(options.out);
  const TrajectoryHeader& header = file.header();
  if (!options.config_path.empty() || !options.overrides.empty()) {
    const Config given = load_config(options.config_path, options.overrides);
    const auto differ = differing_keys(given, header.config);
    if (!differ.empty())
      throw InputError(options.out + " exists and was made with another configuration (keys " + join(differ) +
                       "); resume it without --config/--set, or write to a new --out");
  }
  Engine engine(header.config, file.intact_geometry());
  engine.restore(file.latest_intact_snapshot(std::numeric_limits<std::int64_t>::max()));
  return {header.config, std::move(engine), header};
}

}  // namespace

int run_command(const RunOptions& options) {
  if (!(options.until > 0)) throw InputError("--until must be > 0");
  if (options.snapshot_every && !(*options.snapshot_every > 0)) throw InputError("--snapshot-every must be > 0");
  if (options.series_every && *options.series_every < 1) throw InputError("--series-every must be >= 1 step");

  const bool resuming = file_exists(options.out);
  std::optional<Resumed> resumed;
  Config config;
  if (resuming) {
    resumed.emplace(resume(options));
    config = resumed->config;
  } else {
    config = load_config(options.config_path, options.overrides);
  }
  print_stability(config);
  const std::int64_t series_every = options.series_every.value_or(resuming ? resumed->header.series_every : 20);
  const std::int64_t snapshot_every =
      options.snapshot_every ? std::max<std::int64_t>(1, std::llround(*options.snapshot_every / config.run.dt))
                             : (resuming ? resumed->header.snapshot_every : std::llround(50.0 / config.run.dt));
  const std::int64_t target = steps_of(options.until, config.run.dt, "--until");

  if (!resuming) {
    // Preparation comes first: a failure there leaves no file behind.
    std::fprintf(stderr, "preparing %lld grains (seed %lld)...\n", static_cast<long long>(config.grains.n),
                 static_cast<long long>(config.seed));
    Engine prepared = prepare(config, [](double t, double ke) {
      static auto last = std::chrono::steady_clock::now();
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::seconds(5)) return;
      last = now;
      std::fprintf(stderr, "  compression t = %.0f, kinetic energy per grain %.3g\n", t, ke);
    });
    std::fprintf(stderr, "prepared: W = %.4f\n", prepared.width());
    TrajectoryHeader header{config, to_toml(config), kTrajectoryFormatVersion, code_version(), snapshot_every, series_every};
    Series first;
    first.record(prepared);
    TrajectoryFile::create(options.out, header, prepared.geometry(), first, prepared.capture());
    resumed.emplace(Resumed{config, std::move(prepared), header});
  }
  Engine& engine = resumed->engine;
  std::int64_t last_snapshot = engine.step_count();
  if (engine.step_count() >= target) {
    std::fprintf(stderr, "%s already reaches t = %g (asked for %g): nothing to do\n", options.out.c_str(),
                 engine.time(), options.until);
    return 0;
  }

  Progress progress("run", engine.time(), static_cast<double>(target) * config.run.dt, engine.step_count());
  Series rows;
  try {
    while (engine.step_count() < target) {
      engine.step();
      const std::int64_t step = engine.step_count();
      if (step % series_every == 0) rows.record(engine);
      if (step % snapshot_every == 0 || step == target) {
        TrajectoryFile::append(options.out, last_snapshot, rows, engine.capture());
        rows.clear();
        last_snapshot = step;
      }
      progress.update(engine.time(), step);
    }
  } catch (const SimulationError& e) {
    std::fprintf(stderr, "\nslipfork run: stopped: %s\n%s keeps its last good snapshot, step %lld (t = %g)\n",
                 e.what(), options.out.c_str(), static_cast<long long>(last_snapshot),
                 static_cast<double>(last_snapshot) * config.run.dt);
    return kExitUnphysical;
  }
  progress.finish(engine.time(), engine.step_count());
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
  out << "step,t,X,Z,V_x,X_a,sigma,W,kinetic_energy\n";
  char line[512];
  for (std::size_t k = 0; k < s.size(); ++k) {
    std::snprintf(line, sizeof line, "%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                  static_cast<long long>(s.step[k]), s.t[k], s.X[k], s.Z[k], s.V_x[k], s.X_a[k], s.sigma[k], s.W[k],
                  s.kinetic_energy[k]);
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
  p.kind = parse_kind(o.kind);
  p.shape = parse_shape(o.shape);
  if (o.omega.has_value() == o.pulses.has_value()) throw InputError("give exactly one of --omega and --pulses");
  if (!(o.tau > 0)) throw InputError("--tau must be > 0");
  if (o.pulses && !(*o.pulses > 0)) throw InputError("--pulses must be > 0");
  p.tau = o.tau;
  p.omega = o.omega ? *o.omega : omega_of_pulses(*o.pulses, o.tau);
  if (!(p.omega > 0)) throw InputError("--omega must be > 0");
  if (!(o.alpha >= 0)) throw InputError("--alpha must be >= 0");
  p.alpha = o.alpha;
  const ForkPoint fork = fork_at(TrajectoryFile(o.path), o.at);
  print_fork(fork);
  ReferenceCache cache;
  const Response r = respond(fork, p, cache);
  std::fprintf(stderr, "%s %s, omega = %.6g (n = %.4g pulses over tau = %g), alpha = %g; step dt/%lld\n",
               kind_name(p.kind).c_str(), shape_name(p.shape).c_str(), p.omega, p.omega * p.tau / (2 * std::numbers::pi), p.tau,
               p.alpha, static_cast<long long>(r.k));
  char line[128];
  out << "z,dx,response\n";
  for (const auto& layer : r.layers) {
    std::snprintf(line, sizeof line, "%d,%.10g,%.10g\n", layer.layer, layer.dx, layer.dx / r.normalisation);
    out << line;
  }
  std::snprintf(line, sizeof line, "top,%.10g,%.10g\n", r.dX, r.dX / r.normalisation);
  out << line;
  std::snprintf(line, sizeof line, "dz_top,%.10g,%.10g\n", r.dZ, r.dZ / r.normalisation);
  out << line;
  return 0;
}

int relax_command(const RelaxOptions& o, std::ostream& out) {
  if (!(o.window > 0)) throw InputError("--window must be > 0");
  const ForkPoint fork = fork_at(TrajectoryFile(o.path), o.at);
  print_fork(fork);
  const Relaxation r = relax(fork, o.window, o.every);
  char line[96];
  out << "lag,C\n";
  for (std::size_t k = 0; k < r.lag.size(); ++k) {
    std::snprintf(line, sizeof line, "%.10g,%.10g\n", r.lag[k], r.C[k]);
    out << line;
  }
  return 0;
}

int export_command(const ExportOptions& options) {
  if (options.format != "lammps-data")
    throw InputError("--format '" + options.format + "': expected lammps-data");
  TrajectoryFile file(options.path);
  const Config& config = file.header().config;
  const std::int64_t step = steps_of(options.at, config.run.dt, "--at");
  const auto steps = file.snapshot_steps();
  if (!std::binary_search(steps.begin(), steps.end(), step)) {
    std::ostringstream msg;
    msg << options.path << ": no snapshot at t = " << options.at << " (snapshot times:";
    for (const auto s : steps) msg << " " << static_cast<double>(s) * config.run.dt;
    msg << ")";
    throw InputError(msg.str());
  }
  DynamicState state;
  SceneGeometry geometry;
  try {
    state = file.snapshot(step);
    geometry = file.geometry();
  } catch (const DamagedSnapshot& e) {
    throw InputError(options.path + ": snapshot at t = " + std::to_string(options.at) + " is damaged (" + e.what() + ")");
  }
  Engine engine(config, geometry);
  engine.restore(state);
  const std::string tmp = options.out + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw InputError(options.out + ": cannot write the output file");
    write_lammps_data(engine, out);
    if (!out) throw InputError(options.out + ": writing failed");
  }
  if (std::rename(tmp.c_str(), options.out.c_str()) != 0) throw InputError(options.out + ": cannot write the output file");
  return 0;
}

}  // namespace slipfork
