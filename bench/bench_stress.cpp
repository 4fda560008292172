// Stability probe for bench/run_stress.sh: a driven run at a dt that
// `slipfork run` refuses up front (dt >= the explicit limit 2 / omega_max of
// stability(config)), to see where the engine's guard fires. The scene is
// prepared at a safe step (the smaller of the scene's dt and a quarter of the
// limit), then driven from that same state at --dt for --length; nothing is
// written to disk.
//
// Usage: bench_stress --dt DT [--length T] [--set KEY=VALUE]...
//        bench_stress --limit [--set KEY=VALUE]...   (the limit only)
// Output, one line: `stable ...` or `guard_fired step S t T ... message`, with
// dt / dt_limit; exit 0 either way (2 for bad input).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "engine/prepare.hpp"
#include "engine/steps.hpp"

int main(int argc, char** argv) {
  double dt = 0, length = 20;
  bool limit_only = false;
  std::vector<std::string> overrides;
  CLI::App app{"bench_stress: a driven run past the up-front stability check; where the guard fires"};
  app.add_option("--dt", dt, "step of the driven run");
  app.add_flag("--limit", limit_only, "print `dt_limit X contact_time Y` of stability(config) and stop");
  app.add_option("--length", length, "driven time");
  app.add_option("--set", overrides, "configuration override KEY=VALUE");
  CLI11_PARSE(app, argc, argv);
  try {
    const slipfork::Config config = slipfork::load_config("", overrides);
    const auto limit = slipfork::stability(config);
    if (limit_only) {
      std::printf("dt_limit %.6g contact_time %.6g\n", limit.dt_limit, limit.contact_time);
      return 0;
    }
    if (!(dt > 0) || !(length > 0)) throw slipfork::InputError("--dt and --length must be > 0");
    slipfork::Config prep = config;
    prep.run.dt = std::min(config.run.dt, 0.25 * limit.dt_limit);
    const slipfork::Engine prepared = slipfork::prepare(prep);
    slipfork::Config run = config;
    run.run.dt = dt;
    slipfork::Engine e(run, prepared.geometry());
    e.restore(prepared.capture());
    const std::int64_t steps = std::max<std::int64_t>(1, std::llround(length / dt));
    try {
      e.run_steps(steps);
      std::printf("stable steps %lld dt %.6g dt_over_limit %.4f W_end %.6g ke_per_grain_end %.3g\n",
                  static_cast<long long>(steps), dt, dt / limit.dt_limit, e.width(),
                  e.kinetic_energy() / e.particles().n_grains);
    } catch (const slipfork::SimulationError& err) {
      std::printf("guard_fired step %lld t %.6g dt %.6g dt_over_limit %.4f prep_dt %.6g: %s\n",
                  static_cast<long long>(e.step_count()), e.time(), dt, dt / limit.dt_limit, prep.run.dt, err.what());
    }
  } catch (const slipfork::InputError& err) {
    std::fprintf(stderr, "bench_stress: %s\n", err.what());
    return 2;
  } catch (const slipfork::SimulationError& err) {
    std::printf("guard_fired_in_preparation: %s\n", err.what());
  }
  return 0;
}
