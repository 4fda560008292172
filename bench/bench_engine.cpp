// Engine benchmark: prepares a scene (default: the SPEC scene `paper`),
// drives it to t0, exports the state as a LAMMPS data file, then times
// slipfork alone over a window of steps, on one core. The window's slips are
// detected from the plate velocity every step (threshold slips.threshold).
//
// Usage: bench_engine [--t0 T] [--steps W] [--repeat R] [--data FILE] [--set KEY=VALUE]...
//                     [--lockstep-data FILE] [--lockstep-steps N]
// --repeat R times the window R times from the same state, reporting the fastest.
// Lockstep check (with --lockstep-data): a copy of the exported state with
// every velocity and every history spring set to zero (the part a data file
// cannot carry) is written to FILE and run N steps (default 500), untimed;
// LAMMPS run from FILE must then give the same plate to rounding.
// A loaded bottom plate (--set plates.bottom=loaded) is at rest in the
// lockstep state too, and its height is compared as well.
// With --alternate-with CMD, CMD R is run through the shell after timed run R
// (R = 1 ... repeat), untimed: the script runs LAMMPS there, so the two
// programs' runs alternate and a slow spell of the machine falls on both.
// Output: one `name value` pair per line, machine-readable; the line
// `lammps_vars ...` holds the -var arguments for bench/lammps/fault_read.in
// (-var bottom fixed|loaded included).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "bench/bench_main.hpp"
#include "analysis/slips.hpp"
#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "storage/lammps_export.hpp"
#include "engine/prepare.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

int main(int argc, char** argv) {
  double t0 = 140.0;
  long long window = 20000;
  std::string data_path = "bench_fault.data";
  std::vector<std::string> overrides;
  std::string lockstep_path;
  long long lockstep_steps = 500;
  int repeat = 1;
  CLI::App app{"bench_engine: steps/s of the driven scene, to compare with LAMMPS on the same configuration"};
  app.add_option("--t0", t0, "start of the timed window");
  app.add_option("--steps", window, "steps in the window");
  app.add_option("--data", data_path, "LAMMPS data file of the state at t0");
  app.add_option("--set", overrides, "configuration override KEY=VALUE");
  app.add_option("--repeat", repeat, "timed repeats (fastest counts)");
  app.add_option("--lockstep-data", lockstep_path, "data file of the lockstep check (state at rest)");
  app.add_option("--lockstep-steps", lockstep_steps, "steps of the lockstep check");
  std::string alternate_with;
  app.add_option("--alternate-with", alternate_with, "shell command run as `CMD R` after timed run R");
  CLI11_PARSE(app, argc, argv);
  if (window <= 0 || repeat <= 0 || t0 < 0 || lockstep_steps < 0) {
    std::fprintf(stderr, "bench_engine: --steps and --repeat must be positive, --t0 and --lockstep-steps non-negative\n");
    return 2;
  }

  return run_bench("bench_engine", [&]() -> int {
    const slipfork::Config config = slipfork::load_config("", overrides);
    const double dt = config.run.dt;

    auto clock = Clock::now();
    slipfork::Engine engine = slipfork::prepare(config);
    std::printf("prep_seconds %.3f\n", since(clock));

    const auto n0 = static_cast<std::int64_t>(std::llround(t0 / dt));
    clock = Clock::now();
    engine.run_steps(n0);
    std::printf("drive_to_t0_seconds %.3f\n", since(clock));
    std::printf("t0 %.17g\n", engine.time());

    // Export. The deck's spring acts on LAMMPS's xcm(top,x) = X + mean offset_x.
    const auto& plate = engine.plate();
    const auto& p = engine.particles();
    double xoff = 0;
    for (double o : plate.offset_x) xoff += o;
    xoff /= static_cast<double>(plate.offset_x.size());
    {
      std::ofstream out(data_path);
      if (!out) throw slipfork::InputError("cannot write " + data_path);
      slipfork::write_lammps_data(engine, out);
      if (!out) throw slipfork::InputError("error writing " + data_path);
    }
    std::printf("data_file %s\n", data_path.c_str());
    std::printf("atoms %d\n", p.total());
    std::printf("top_spheres %d\n", p.n_top);
    std::printf("export_anchor %.17g\n", engine.anchor());
    std::printf("export_plate_X %.17g\n", plate.X);
    std::printf("export_plate_VX %.17g\n", plate.VX);
    std::printf("export_W %.17g\n", engine.width());
    const bool loaded = engine.bottom_plate().loaded;
    std::printf("bottom %s\n", loaded ? "loaded" : "fixed");
    std::printf("export_bottom_Z %.17g\n", engine.bottom_height());
    std::printf("lammps_vars -var xa0 %.17g -var xoff %.17g -var kn %.17g -var kt %.17g -var gn %.17g"
                " -var gt %.17g -var mu %.17g -var dt %.17g -var skin %.17g -var kd %.17g -var vd %.17g"
                " -var load %.17g -var bottom %s\n",
                engine.anchor(), xoff, config.contact.kn, config.kt_resolved(), config.contact.gamma_n,
                config.contact.gamma_t, config.contact.mu, dt, config.neighbour.skin, config.drive.kd,
                config.drive.vd, config.load.p0 * config.box.lx * config.box.ly, loaded ? "loaded" : "fixed");
    std::fflush(stdout);

    // The timed window, run `repeat` times from copies of the exported state
    // (the trajectory is the same every time; the fastest run is reported, the
    // others only absorb noise from other work on the machine). The plate's
    // (t, X, V_x) is sampled every step (three stores per step, within the
    // timing) for the project's slip detector.
    const slipfork::Engine start = engine;
    struct Run {
      double seconds, cpu_seconds, integ, neigh, contacts;
      std::int64_t builds, near_refreshes;
    };
    std::vector<double> ts, xs, vxs;
    double w_min = 0, w_max = 0, w_sum = 0;
    // One window from the exported state; the phase timers (four clock reads
    // a step, which the product's steps do not make) only where asked.
    auto run_window = [&](bool time_phases) {
      engine = start;
      engine.time_phases(time_phases);
      const slipfork::PhaseTimes before = engine.times();
      const std::int64_t builds_before = engine.neighbours().builds();
      const std::int64_t refreshes_before = engine.near_refreshes();
      ts.clear();
      xs.clear();
      vxs.clear();
      ts.reserve(window + 1);
      xs.reserve(window + 1);
      vxs.reserve(window + 1);
      ts.push_back(engine.time());
      xs.push_back(plate.X);
      vxs.push_back(plate.VX);
      w_min = w_max = engine.width();
      w_sum = 0;
      const std::clock_t cpu_start = std::clock();
      clock = Clock::now();
      for (long long s = 0; s < window; ++s) {
        engine.step();
        ts.push_back(engine.time());
        xs.push_back(plate.X);
        vxs.push_back(plate.VX);
        const double w = engine.width();
        w_min = std::min(w_min, w);
        w_max = std::max(w_max, w);
        w_sum += w;
      }
      const double seconds = since(clock);
      const double cpu_seconds = static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
      const slipfork::PhaseTimes& after = engine.times();
      return Run{seconds,
                 cpu_seconds,
                 after.integration - before.integration,
                 after.neighbours - before.neighbours,
                 after.contacts - before.contacts,
                 engine.neighbours().builds() - builds_before,
                 engine.near_refreshes() - refreshes_before};
    };
    std::vector<Run> runs;
    for (int r = 0; r < repeat; ++r) {
      runs.push_back(run_window(false));
      if (!alternate_with.empty()) {
        std::fflush(stdout);
        const std::string command = alternate_with + " " + std::to_string(r + 1);
        if (std::system(command.c_str()) != 0) throw std::runtime_error("--alternate-with: `" + command + "` failed");
      }
    }
    // the phases' shares, from one more window with the timers on (the same
    // trajectory: the series and the end state below are the same either way)
    const Run phased = run_window(true);
    const Run best = *std::min_element(runs.begin(), runs.end(),
                                       [](const Run& a, const Run& b) { return a.seconds < b.seconds; });
    const double seconds = best.seconds;
    const double phases = phased.integ + phased.neigh + phased.contacts;

    std::printf("window_steps %lld\n", window);
    std::printf("window_time_units %.6g\n", static_cast<double>(window) * dt);
    std::printf("slipfork_repeats_steps_per_s");
    for (const Run& r : runs) std::printf(" %.1f", static_cast<double>(window) / r.seconds);
    std::printf("\n");
    std::printf("slipfork_seconds %.4f\n", seconds);
    // below 100 % the core was shared with other work: the timing is pessimistic
    std::printf("slipfork_cpu_use_percent %.1f\n", 100 * best.cpu_seconds / seconds);
    std::printf("slipfork_steps_per_s %.1f\n", static_cast<double>(window) / seconds);
    std::printf("slipfork_us_per_step_per_atom %.4f\n", 1e6 * seconds / static_cast<double>(window) / p.total());
    // the phases, from the window with the timers on: its seconds, their shares
    std::printf("slipfork_integration_s %.4f %.1f%%\n", phased.integ, 100 * phased.integ / phased.seconds);
    std::printf("slipfork_neighbours_s %.4f %.1f%%\n", phased.neigh, 100 * phased.neigh / phased.seconds);
    std::printf("slipfork_contacts_s %.4f %.1f%%\n", phased.contacts, 100 * phased.contacts / phased.seconds);
    std::printf("slipfork_other_s %.4f %.1f%%\n", phased.seconds - phases,
                100 * (phased.seconds - phases) / phased.seconds);
    std::printf("neighbour_builds %lld\n", static_cast<long long>(best.builds));
    // the near pairs (Engine): refreshes in the window (list builds refresh them too)
    std::printf("near_refreshes %lld\n", static_cast<long long>(best.near_refreshes));
    {
      // listed pairs that touch at the end of the window: the rest cost only a distance
      const auto& row = engine.neighbours().row_start();
      const auto& partner = engine.neighbours().partner();
      const slipfork::PeriodicBox box{config.box.lx, config.box.ly};
      std::size_t touching = 0;
      for (int i = 0; i < p.n_grains; ++i)
        for (int k = row[i]; k < row[i + 1]; ++k) {
          const int j = partner[k];
          double dx, dy, dz;
          const double rsq = box.separation(p.x.data(), p.y.data(), p.z.data(), i, j, dx, dy, dz);
          const double reach = p.radius[i] + p.radius[j];
          touching += rsq < reach * reach;
        }
      std::printf("neighbour_pairs %zu\n", engine.neighbours().pairs());
      std::printf("pairs_in_contact %zu\n", touching);
      std::printf("near_pairs %zu\n", engine.near_pairs());
      std::printf("contacts_ns_per_listed_pair %.2f\n",
                  1e9 * best.contacts / static_cast<double>(window) / static_cast<double>(engine.neighbours().pairs()));
    }
    // Slips under way at either end of the window are cut by it: the
    // detector drops one still running at the end; one running at the start
    // is counted from the window's first sample.
    const double threshold = config.slips.threshold;
    const auto slips = slipfork::detect_slips(ts, vxs, xs, threshold);
    double largest = 0, largest_t = 0;
    for (const auto& slip : slips)
      if (slip.size > largest) {
        largest = slip.size;
        largest_t = slip.t_start;
      }
    std::printf("slips %zu\n", slips.size());
    std::printf("slip_in_progress_at_start %d\n", vxs.front() > threshold ? 1 : 0);
    std::printf("slip_in_progress_at_end %d\n", vxs.back() > threshold ? 1 : 0);
    std::printf("largest_slip %.6g\n", largest);
    std::printf("largest_slip_start_t %.6g\n", largest_t);
    std::printf("window_plate_advance %.6g\n", xs.back() - xs.front());
    std::printf("end_plate_X %.17g\n", plate.X);
    std::printf("end_anchor %.17g\n", engine.anchor());
    std::printf("end_W %.17g\n", engine.width());
    std::printf("end_bottom_Z %.17g\n", engine.bottom_height());
    std::printf("window_W_min_mean_max %.6f %.6f %.6f\n", w_min, w_sum / static_cast<double>(window), w_max);
    std::printf("end_kinetic_energy_per_grain %.6g\n", engine.kinetic_energy() / p.n_grains);

    if (!lockstep_path.empty()) {
      slipfork::Engine twin = start;
      auto& q = twin.mutable_particles();
      for (int i = 0; i < q.n_grains; ++i) q.vx[i] = q.vy[i] = q.vz[i] = q.wx[i] = q.wy[i] = q.wz[i] = 0;
      twin.mutable_plate().VX = twin.mutable_plate().VZ = 0;
      twin.mutable_bottom_plate().VZ = 0;  // a loaded bottom plate at rest too (reset_forces places it)
      twin.reset_forces();  // zero history; forces of the state as LAMMPS's setup computes them
      std::ofstream out(lockstep_path);
      slipfork::write_lammps_data(twin, out);
      out.close();
      if (!out) throw slipfork::InputError("error writing " + lockstep_path);
      twin.run_steps(lockstep_steps);
      std::printf("lockstep_data %s\n", lockstep_path.c_str());
      std::printf("lockstep_steps %lld\n", lockstep_steps);
      std::printf("lockstep_plate_X %.17g\n", twin.plate().X);
      std::printf("lockstep_plate_Z %.17g\n", twin.plate().Z);
      std::printf("lockstep_plate_VX %.17g\n", twin.plate().VX);
      // the bottom plate's height: LAMMPS's xcm(bot,z), constant when it is fixed
      std::printf("lockstep_bottom_Z %.17g\n", twin.bottom_height());
      std::printf("lockstep_bottom_VZ %.17g\n", twin.bottom_plate().VZ);
    }
    return 0;
  });
}
