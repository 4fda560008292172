// Replica benchmark: prepares a scene (default: the SPEC scene), drives it to
// t0, takes a ForkPoint straight from the driven engine (no trajectory file),
// then, on one core:
//  1. side by side, steps/s of a driven step, a reference replica, a perturbed
//     replica (P+ train) and a relaxation replica over tau, each as a ratio to
//     the driven step (replicas timed whole: engine set-up, steps, outputs);
//  2. what each kind of replica saves by computing only what its outputs need:
//     (a) a master Series row every --series-every steps in a reference
//     replica, (b) layer profiles at the end of a relaxation replica, (c) a
//     VelocityCorrelation point every --corr-every steps in a perturbed
//     replica; each timed directly (the skipped calls alone, inside a variant
//     loop that does them) and as the difference of the whole variant minus the
//     library's replica, in % of the library's replica time;
//  3. the reference cache over one fork: --frequencies values of n pulses
//     log-spaced in [--n-min, --n-max], P+ train, alpha --alpha, all through
//     respond() with one ReferenceCache, against a fresh cache per frequency
//     (measured) and against the cached run plus the reference run time of
//     every cache hit (estimated).
// Timings are the fastest of --repeat runs, interleaved so that noise from
// other work on the machine falls on every kind alike. Bitwise checks make
// sure the variants run the library's dynamics.
//
// Usage: bench_replicas [--t0 T] [--tau TAU] [--pulses N] [--alpha A] [--every S]
//                       [--series-every S] [--corr-every S] [--repeat R]
//                       [--frequencies F] [--n-min N] [--n-max N] [--cache-repeat R] [--no-uncached]
//                       [--set KEY=VALUE]...
// Output: one `name value...` line per figure; the last line reproduces them.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "bench/bench_main.hpp"
#include "analysis/correlation.hpp"
#include "analysis/layers.hpp"
#include "engine/batched_engine.hpp"
#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "engine/prepare.hpp"
#include "storage/snapshot.hpp"
#include "storage/trajectory_file.hpp"
#include "replica/fork.hpp"
#include "replica/perturbation.hpp"
#include "replica/replica.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

bool same_end(const slipfork::ReplicaEnd& a, double X, double Z) { return a.plate_X == X && a.plate_Z == Z; }

bool same_response(const slipfork::Response& a, const slipfork::Response& b) {
  if (a.dX != b.dX || a.dZ != b.dZ || a.k != b.k || a.layers.size() != b.layers.size()) return false;
  for (std::size_t i = 0; i < a.layers.size(); ++i)
    if (a.layers[i].layer != b.layers[i].layer || a.layers[i].dx != b.layers[i].dx) return false;
  return true;
}

std::string fmt(double v) {
  char s[64];
  std::snprintf(s, sizeof s, "%.10g", v);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  double t0 = 140.0, tau = 10.0, pulses = 10.0, alpha = 0.02;
  long long every = 10, series_every = 20, corr_every = 10;
  int repeat = 7, frequencies = 16, cache_repeat = 3;
  double n_min = 1.0, n_max = 1000.0;
  int batch_lanes = 16, batch_repeat = 5;
  bool batched_only = false;
  double batch_omega_min = 1.0, batch_omega_max = 9.0;
  std::vector<int> batch_widths{5, 8, 13, 16};
  int batch_forks = 0;  // 0: as a sweep's unit takes them (forks_to_fill)
  double batch_fork_spacing = 1.0;
  bool uncached = true;
  std::vector<std::string> overrides;
  CLI::App app{"bench_replicas: replica steps/s beside a driven step, skipped work, the reference cache"};
  app.add_option("--t0", t0, "fork time");
  app.add_option("--tau", tau, "replica duration");
  app.add_option("--pulses", pulses, "pulses of the perturbed replica");
  app.add_option("--alpha", alpha, "amplitude");
  app.add_option("--every", every, "steps between relaxation correlation points");
  app.add_option("--series-every", series_every, "steps between series rows of the skipped-work variant");
  app.add_option("--corr-every", corr_every, "steps between correlation points of the skipped-work variant");
  app.add_option("--repeat", repeat, "timed repeats (fastest counts)");
  app.add_option("--cache-repeat", cache_repeat, "repeats of the cache sweep");
  app.add_option("--frequencies", frequencies, "frequencies of the cache sweep");
  app.add_option("--n-min", n_min, "fewest pulses of the cache sweep");
  app.add_option("--n-max", n_max, "most pulses of the cache sweep");
  app.add_flag("!--no-uncached", uncached, "skip the fresh-cache comparison");
  app.add_flag("--batched-only", batched_only, "only the batched-vs-solo comparison (section 4)");
  app.add_option("--batch-lanes", batch_lanes, "lanes of the batched-vs-solo comparison (the reference + P+ trains)");
  app.add_option("--batch-repeat", batch_repeat, "repeats of the batched-vs-solo comparison (fastest counts)");
  app.add_option("--batch-omega-min", batch_omega_min, "lowest frequency of the batch's trains");
  app.add_option("--batch-omega-max", batch_omega_max, "highest frequency of the batch's trains");
  app.add_option("--batch-widths", batch_widths, "replicas per fork timed batched")->delimiter(',');
  app.add_option("--batch-forks", batch_forks,
                 "forks whose replicas --batch-widths fills lanes across (0: as many as a sweep's unit takes)");
  app.add_option("--batch-fork-spacing", batch_fork_spacing, "time between those forks (ending at --t0)");
  app.add_option("--set", overrides, "configuration override KEY=VALUE");
  CLI11_PARSE(app, argc, argv);
  // the forks driven to before t0: what the widest --batch-widths unit reads
  const int most_forks = batch_forks > 0 ? batch_forks : static_cast<int>(slipfork::kMostForksTogether);
  if (!(t0 >= 0) || !(tau > 0) || !(pulses > 0) || !(alpha > 0) || every < 1 || series_every < 1 || corr_every < 1 ||
      repeat < 1 || cache_repeat < 1 || frequencies < 1 || !(n_min > 0) || !(n_max >= n_min) || batch_lanes < 2 ||
      batch_repeat < 1 || !(batch_omega_min > 0) || !(batch_omega_max >= batch_omega_min) || batch_forks < 0 ||
      !(batch_fork_spacing > 0) || !(t0 - (most_forks - 1) * batch_fork_spacing >= 0)) {
    std::fprintf(stderr, "bench_replicas: need --t0 >= 0; --tau, --pulses, --alpha, --every, --series-every, --corr-every, "
                         "--repeat, --frequencies, --n-min, --batch-fork-spacing > 0; --batch-forks >= 0; --n-max >= --n-min; "
                         "--t0 >= (forks - 1) --batch-fork-spacing (forks: --batch-forks, or 8 when 0)\n");
    return 2;
  }

  return run_bench("bench_replicas", [&]() -> int {
    const auto run_clock = Clock::now();
    const std::clock_t run_cpu = std::clock();
    const slipfork::Config config = slipfork::load_config("", overrides);
    const double dt = config.run.dt;

    auto clock = Clock::now();
    slipfork::Engine driven = slipfork::prepare(config);
    std::printf("prep_seconds %.3f\n", since(clock));
    clock = Clock::now();
    // the forks before t0 that section 4's batch widths fill lanes across
    const std::int64_t t0_step = std::llround(t0 / dt), spacing_steps = std::llround(batch_fork_spacing / dt);
    auto fork_here = [&] {
      return slipfork::ForkPoint{config,        driven.geometry(), driven.capture(),      driven.step_count(),
                                 driven.time(), driven.anchor(),   driven.shear_stress(), 0};
    };
    std::vector<slipfork::ForkPoint> task_forks;
    for (int f = most_forks - 1; f > 0; --f) {
      driven.run_steps(t0_step - f * spacing_steps - driven.step_count());
      task_forks.push_back(fork_here());
    }
    driven.run_steps(t0_step - driven.step_count());
    std::printf("drive_to_t0_seconds %.3f\n", since(clock));

    clock = Clock::now();
    const slipfork::ForkPoint fork = fork_here();
    task_forks.push_back(fork);
    std::printf("fork_capture_seconds %.6f\n", since(clock));
    std::printf("grains %d\n", driven.particles().n_grains);
    std::printf("atoms %d\n", driven.particles().total());
    std::printf("dt %.6g\n", dt);
    std::printf("fork_t %.17g\n", fork.time);
    std::printf("fork_step %lld\n", static_cast<long long>(fork.step));
    std::printf("fork_sigma_over_p0 %.6g\n", fork.sigma / config.load.p0);
    std::printf("fork_plate_VX %.6g\n", driven.plate().VX);
    std::printf("tau %.6g\n", tau);
    const std::int64_t steps = static_cast<std::int64_t>(std::llround(tau / dt));
    std::printf("replica_steps %lld\n", static_cast<long long>(steps));
    std::printf("repeat %d\n", repeat);
    std::fflush(stdout);

    slipfork::Perturbation pert;
    pert.kind = slipfork::PulseKind::PressurePlus;
    pert.shape = slipfork::PulseShape::Train;
    pert.tau = tau;
    pert.alpha = alpha;
    pert.omega = slipfork::omega_of_pulses(pulses, tau);
    const std::int64_t pert_k = slipfork::step_divisor(pert.omega, dt);
    std::printf("perturbed P+ train pulses %.6g omega %.6g alpha %.6g k %lld\n", pulses, pert.omega, alpha,
                static_cast<long long>(pert_k));
    std::printf("relaxation window %.6g every %lld\n", tau, every);

    if (!batched_only) {
    // ---- 1. side by side -------------------------------------------------
    // Bitwise checks first (untimed): a reference replica continues the driven
    // engine with the drive stopped; an alpha = 0 perturbation is the reference.
    const slipfork::ReplicaEnd reference_end = slipfork::run_replica(fork, 1, tau, nullptr);
    {
      slipfork::Engine stopped = driven;
      stopped.stop_drive(fork.anchor);
      stopped.run_steps(steps);
      std::printf("check_reference_equals_stopped_driven_copy %d\n",
                  same_end(reference_end, stopped.plate().X, stopped.plate().Z) ? 1 : 0);
      slipfork::Perturbation zero = pert;
      zero.alpha = 0;
      const slipfork::ReplicaEnd z = slipfork::run_replica(fork, 1, tau, &zero);
      std::printf("check_alpha0_equals_reference %d\n", same_end(reference_end, z.plate_X, z.plate_Z) ? 1 : 0);
    }

    const double inf = 1e300;
    double t_driven = inf, t_setup = inf, t_ref = inf, t_pert = inf, t_relax = inf;
    double t_series_variant = inf, t_series_extra = inf, t_corr_variant = inf, t_corr_extra = inf;
    std::vector<double> r_driven, r_ref, r_pert, r_relax;
    std::size_t series_rows = 0, corr_points = 0;
    bool series_same = true, corr_same = true;
    slipfork::ReplicaEnd pert_end;
    const double replica_window = tau;
    for (int r = 0; r < repeat; ++r) {
      {
        slipfork::Engine copy = driven;  // the copy is not timed: a driven run has its engine already
        clock = Clock::now();
        copy.run_steps(steps);
        const double s = since(clock);
        t_driven = std::min(t_driven, s);
        r_driven.push_back(s);
      }
      {
        clock = Clock::now();
        slipfork::Engine e = slipfork::replica_engine(fork, 1);
        t_setup = std::min(t_setup, since(clock));
      }
      {
        clock = Clock::now();
        const slipfork::ReplicaEnd end = slipfork::run_replica(fork, 1, tau, nullptr);
        const double s = since(clock);
        t_ref = std::min(t_ref, s);
        r_ref.push_back(s);
      }
      {
        clock = Clock::now();
        pert_end = slipfork::run_replica(fork, pert_k, tau, &pert);
        const double s = since(clock);
        t_pert = std::min(t_pert, s);
        r_pert.push_back(s);
      }
      {
        clock = Clock::now();
        const slipfork::Relaxation rel = slipfork::relax(fork, replica_window, every);
        const double s = since(clock);
        t_relax = std::min(t_relax, s);
        r_relax.push_back(s);
      }
      // (a) a reference replica that also records a master Series row every series_every steps
      {
        double extra = 0;
        clock = Clock::now();
        slipfork::Engine e = slipfork::replica_engine(fork, 1);
        slipfork::Series series;
        for (std::int64_t m = 0; m < steps;) {
          const std::int64_t n = std::min<std::int64_t>(series_every, steps - m);
          e.run_steps(n);
          m += n;
          if (n == series_every) {
            const auto c = Clock::now();
            series.record(e);
            extra += since(c);
          }
        }
        const auto layers = slipfork::layer_profile(e);
        const double s = since(clock);
        t_series_variant = std::min(t_series_variant, s);
        t_series_extra = std::min(t_series_extra, extra);
        series_rows = series.size();
        series_same = series_same && same_end(reference_end, e.plate().X, e.plate().Z) && layers.size() == reference_end.layers.size();
      }
      // (c) a perturbed replica that also accumulates a VelocityCorrelation every corr_every steps
      {
        double extra = 0;
        clock = Clock::now();
        slipfork::Engine e = slipfork::replica_engine(fork, pert_k);
        slipfork::install_pulse(e, fork, pert);
        const std::int64_t psteps = steps * pert_k;
        const slipfork::Particles& g = e.particles();
        slipfork::VelocityCorrelation corr;
        auto c = Clock::now();
        corr.set_origin(g.vx.data(), g.vy.data(), g.vz.data(), g.n_grains);
        corr.add(0.0, g.vx.data(), g.vy.data(), g.vz.data());
        extra += since(c);
        for (std::int64_t m = 0; m < psteps;) {
          const std::int64_t n = std::min<std::int64_t>(corr_every, psteps - m);
          e.run_steps(n);
          m += n;
          if (n == corr_every) {
            c = Clock::now();
            corr.add(static_cast<double>(m) * e.dt(), g.vx.data(), g.vy.data(), g.vz.data());
            extra += since(c);
          }
        }
        const auto layers = slipfork::layer_profile(e);
        const double s = since(clock);
        t_corr_variant = std::min(t_corr_variant, s);
        t_corr_extra = std::min(t_corr_extra, extra);
        corr_points = corr.values().size();
        corr_same = corr_same && same_end(pert_end, e.plate().X, e.plate().Z) && layers.size() == pert_end.layers.size();
      }
    }
    std::printf("check_series_variant_same_dynamics %d\n", series_same ? 1 : 0);
    std::printf("check_correlation_variant_same_dynamics %d\n", corr_same ? 1 : 0);

    auto rate = [&](double seconds, std::int64_t n) { return static_cast<double>(n) / seconds; };
    auto repeats = [&](const char* name, const std::vector<double>& v, std::int64_t n) {
      std::printf("%s_repeats_steps_per_s", name);
      for (double s : v) std::printf(" %.1f", rate(s, n));
      std::printf("\n");
    };
    const double driven_rate = rate(t_driven, steps);
    repeats("driven", r_driven, steps);
    repeats("reference", r_ref, steps);
    repeats("perturbed", r_pert, steps * pert_k);
    repeats("relaxation", r_relax, steps);
    std::printf("driven_seconds %.5f\n", t_driven);
    std::printf("driven_steps_per_s %.1f\n", driven_rate);
    std::printf("replica_setup_seconds %.6f\n", t_setup);
    std::printf("replica_setup_in_driven_steps %.1f\n", t_setup / t_driven * static_cast<double>(steps));
    auto side = [&](const char* name, double seconds, std::int64_t n) {
      std::printf("%s_seconds %.5f\n", name, seconds);
      std::printf("%s_steps_per_s %.1f\n", name, rate(seconds, n));
      std::printf("%s_ratio_to_driven %.4f\n", name, rate(seconds, n) / driven_rate);
    };
    side("reference", t_ref, steps);
    side("perturbed", t_pert, steps * pert_k);
    side("relaxation", t_relax, steps);
    std::fflush(stdout);

    // ---- 2. what skipping saves -------------------------------------------
    // (a) master series in a reference replica
    std::printf("skip_series_every_steps %lld\n", series_every);
    std::printf("skip_series_rows_per_replica %zu\n", series_rows);
    std::printf("skip_series_us_per_row %.4f\n", series_rows ? 1e6 * t_series_extra / static_cast<double>(series_rows) : 0.0);
    std::printf("skip_series_direct_seconds_per_replica %.6f\n", t_series_extra);
    std::printf("skip_series_direct_saving_percent %.4f\n", 100 * t_series_extra / t_ref);
    std::printf("skip_series_variant_seconds %.5f\n", t_series_variant);
    std::printf("skip_series_difference_saving_percent %.4f\n", 100 * (t_series_variant - t_ref) / t_ref);

    // (b) layer profiles at the end of a relaxation replica
    {
      slipfork::Engine e = slipfork::replica_engine(fork, 1);
      e.run_steps(steps);
      const int calls = 2000;
      double best = inf, total = 0;
      std::size_t layers = 0;
      for (int c = 0; c < calls; ++c) {
        clock = Clock::now();
        const auto profile = slipfork::layer_profile(e);
        const double s = since(clock);
        layers = profile.size();
        best = std::min(best, s);
        total += s;
      }
      std::printf("skip_layers_count %zu\n", layers);
      std::printf("skip_layers_seconds_per_replica_best_mean %.8f %.8f\n", best, total / calls);
      std::printf("skip_layers_saving_percent %.4f\n", 100 * (total / calls) / t_relax);
      std::printf("skip_layers_in_driven_steps %.3f\n", (total / calls) / t_driven * static_cast<double>(steps));
    }

    // (c) correlations in a perturbed replica
    std::printf("skip_correlation_every_steps %lld\n", corr_every);
    std::printf("skip_correlation_points_per_replica %zu\n", corr_points);
    std::printf("skip_correlation_us_per_point %.4f\n",
                corr_points ? 1e6 * t_corr_extra / static_cast<double>(corr_points) : 0.0);
    std::printf("skip_correlation_direct_seconds_per_replica %.6f\n", t_corr_extra);
    std::printf("skip_correlation_direct_saving_percent %.4f\n", 100 * t_corr_extra / t_pert);
    std::printf("skip_correlation_variant_seconds %.5f\n", t_corr_variant);
    std::printf("skip_correlation_difference_saving_percent %.4f\n", 100 * (t_corr_variant - t_pert) / t_pert);
    std::fflush(stdout);

    // ---- 3. reference cache over 16 frequencies of one fork ---------------
    std::vector<slipfork::Perturbation> ps;
    for (int i = 0; i < frequencies; ++i) {
      const double n = frequencies == 1 ? n_min : n_min * std::pow(n_max / n_min, static_cast<double>(i) / (frequencies - 1));
      slipfork::Perturbation p = pert;
      p.omega = slipfork::omega_of_pulses(n, tau);
      ps.push_back(p);
    }
    std::printf("cache_frequencies %d\n", frequencies);
    std::printf("cache_pulses_range %.6g %.6g\n", n_min, n_max);
    // Each repetition: the sweep with one cache, the reference alone once per
    // distinct k, the sweep with a fresh cache per frequency; the fastest of
    // each counts (per frequency and in total).
    std::vector<slipfork::Response> cached(ps.size()), fresh(ps.size());
    std::vector<double> t_cached(ps.size(), inf), t_fresh(ps.size(), inf);
    std::vector<bool> hit(ps.size());
    std::map<std::int64_t, double> t_reference;
    std::int64_t steps_cached = 0, steps_fresh = 0;
    double cache_wall = inf, fresh_wall = inf;
    std::size_t cache_runs = 0;
    bool identical = true;
    for (int r = 0; r < cache_repeat; ++r) {
      slipfork::ReferenceCache cache;
      steps_cached = steps_fresh = 0;
      clock = Clock::now();
      for (std::size_t i = 0; i < ps.size(); ++i) {
        const std::size_t runs_before = cache.runs();
        const auto c = Clock::now();
        const slipfork::Response resp = slipfork::respond(fork, ps[i], cache);
        t_cached[i] = std::min(t_cached[i], since(c));
        if (r == 0) cached[i] = resp;
        identical = identical && same_response(resp, cached[i]);
        hit[i] = cache.runs() == runs_before;
        steps_cached += steps * resp.k * (hit[i] ? 1 : 2);
        steps_fresh += 2 * steps * resp.k;
      }
      cache_wall = std::min(cache_wall, since(clock));
      cache_runs = cache.runs();
      std::map<std::int64_t, bool> distinct;
      for (const auto& resp : cached) distinct[resp.k] = true;
      for (const auto& [k, unused] : distinct) {
        const auto c = Clock::now();
        slipfork::run_replica(fork, k, tau, nullptr);
        const double s = since(c);
        t_reference[k] = t_reference.count(k) ? std::min(t_reference[k], s) : s;
      }
      if (uncached) {
        clock = Clock::now();
        for (std::size_t i = 0; i < ps.size(); ++i) {
          slipfork::ReferenceCache own;
          const auto c = Clock::now();
          fresh[i] = slipfork::respond(fork, ps[i], own);
          t_fresh[i] = std::min(t_fresh[i], since(c));
          identical = identical && same_response(fresh[i], cached[i]);
        }
        fresh_wall = std::min(fresh_wall, since(clock));
      }
    }
    double estimate = cache_wall;
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (hit[i]) estimate += t_reference[cached[i].k];
    std::printf("# frequency i n omega k cache_hit seconds_cached seconds_fresh_cache dX_over_alphaP0\n");
    for (std::size_t i = 0; i < ps.size(); ++i)
      std::printf("frequency %zu %.6g %.6g %lld %d %.4f %.4f %.6g\n", i, ps[i].omega * tau / (2 * std::numbers::pi), ps[i].omega,
                  static_cast<long long>(cached[i].k), hit[i] ? 1 : 0, t_cached[i], t_fresh[i],
                  cached[i].dX / cached[i].normalisation);
    std::printf("# reference_seconds k seconds steps_per_s\n");
    for (const auto& [k, s] : t_reference)
      std::printf("reference_seconds %lld %.4f %.1f\n", static_cast<long long>(k), s,
                  static_cast<double>(steps * k) / s);
    std::printf("cache_repeat %d\n", cache_repeat);
    std::printf("cache_runs %zu\n", cache_runs);
    std::printf("cache_steps_with_cache %lld\n", static_cast<long long>(steps_cached));
    std::printf("cache_steps_without_cache %lld\n", static_cast<long long>(steps_fresh));
    std::printf("cache_wall_seconds %.3f\n", cache_wall);
    std::printf("cache_estimated_without_seconds %.3f\n", estimate);
    std::printf("cache_estimated_saving_seconds %.3f\n", estimate - cache_wall);
    std::printf("cache_estimated_saving_percent %.2f\n", 100 * (estimate - cache_wall) / estimate);
    if (uncached) {
      std::printf("cache_fresh_per_frequency_wall_seconds %.3f\n", fresh_wall);
      std::printf("cache_measured_saving_seconds %.3f\n", fresh_wall - cache_wall);
      std::printf("cache_measured_saving_percent %.2f\n", 100 * (fresh_wall - cache_wall) / fresh_wall);
      std::printf("check_responses_identical_cached_fresh_and_repeated %d\n", identical ? 1 : 0);
    }

    }  // sections 1-3

    // ---- 4. batched replicas against the same replicas alone --------------
    // The reference and batch_lanes - 1 P+ trains (alpha --alpha) at
    // frequencies spaced evenly over [--batch-omega-min, --batch-omega-max]
    // (the demo's range: all at k = 1), from this fork over tau: alone, one
    // Engine each (set-up, steps), and as respond_all runs them, lanes of
    // BatchedEngines of batch_size() lanes (set-up, steps); alternated,
    // --batch-repeat pairs. Every lane's final state must equal
    // its solo run's bit for bit; batched_vs_solo is the median of the
    // pairs' ratios, each pair a solo run then a batched one. Then, per
    // --batch-widths entry w, w replicas per fork at as many forks as a
    // sweep's unit takes them (forks_to_fill; or --batch-forks), run as
    // respond_all runs that unit, alternated with the same replicas alone in
    // the same way.
    // Timed in CPU seconds of this thread: on a shared machine wall time
    // carries other work's noise, CPU time much less of it.
    {
      double cpu_clock = 0;
      auto lane_pulses = [&](int lanes) {
        std::vector<slipfork::Perturbation> out;
        for (int l = 1; l < lanes; ++l) {
          slipfork::Perturbation p = pert;
          p.omega = lanes == 2 ? batch_omega_min
                               : batch_omega_min + (batch_omega_max - batch_omega_min) * (l - 1) / (lanes - 2);
          out.push_back(p);
        }
        return out;
      };
      // One batch whose lane l is perturbed by lane_pert[l] (none: a reference), run over tau.
      auto run_lanes = [&](const std::vector<const slipfork::Perturbation*>& lane_pert) {
        const slipfork::Engine prototype = slipfork::replica_engine(fork, 1);
        slipfork::BatchedEngine batch(prototype, static_cast<int>(lane_pert.size()));
        for (std::size_t l = 0; l < lane_pert.size(); ++l)
          if (lane_pert[l])
            batch.set_plate_forcing(static_cast<int>(l),
                                    slipfork::pulse_forcing(fork, *lane_pert[l], batch.step_count(static_cast<int>(l)), batch.dt()),
                                    lane_pert[l]->plates == slipfork::PulsePlates::Both);
        batch.run_steps(steps);
        return batch;
      };
      // The reference and ps: lane 0 and the lanes after it.
      auto with_reference = [](const std::vector<slipfork::Perturbation>& ps) {
        std::vector<const slipfork::Perturbation*> all{nullptr};
        for (const auto& p : ps) all.push_back(&p);
        return all;
      };
      auto run_alone = [&](const slipfork::Perturbation* p) {
        slipfork::Engine e = slipfork::replica_engine(fork, 1);
        if (p) slipfork::install_pulse(e, fork, *p);
        e.run_steps(steps);
        return e.capture();
      };
      // The reference and ps as respond_all runs them: batches of
      // batch_size() lanes, what remains alone; every lane's final state.
      std::string batching;
      long long near_refreshes = 0, near_pairs = 0, list_builds = 0;
      auto run_as_respond_all = [&](const std::vector<slipfork::Perturbation>& ps) {
        const std::vector<const slipfork::Perturbation*> all = with_reference(ps);
        std::vector<slipfork::DynamicState> out;
        batching.clear();
        for (std::size_t next = 0; next < all.size();) {
          const int take = slipfork::batch_size(all.size() - next);
          if (take == 0) {
            batching += " " + std::to_string(all.size() - next) + " alone";
            for (; next < all.size(); ++next) out.push_back(run_alone(all[next]));
            break;
          }
          batching += " " + std::to_string(take);
          const slipfork::BatchedEngine batch =
              run_lanes(std::vector<const slipfork::Perturbation*>(all.begin() + next, all.begin() + next + take));
          for (int l = 0; l < take; ++l) out.push_back(batch.capture(l));
          list_builds = batch.list_builds();
          near_refreshes = batch.near_refreshes();
          near_pairs = static_cast<long long>(batch.near_pairs());
          next += take;
        }
        return out;
      };
      const auto ps = lane_pulses(batch_lanes);
      for (const auto& p : ps)
        if (slipfork::step_divisor(p.omega, dt) != 1) throw slipfork::InputError("--batch-omega-max: every lane must have k = 1");
      double t_solo = 1e300, t_batch = 1e300;
      std::vector<double> pair_ratios;  // solo then batched, alternated: each pair's ratio
      bool equal = true;
      for (int r = 0; r < batch_repeat; ++r) {
        cpu_clock = thread_cpu_seconds();
        std::vector<slipfork::DynamicState> alone;
        alone.push_back(run_alone(nullptr));
        for (const auto& p : ps) alone.push_back(run_alone(&p));
        const double solo = thread_cpu_seconds() - cpu_clock;
        cpu_clock = thread_cpu_seconds();
        const std::vector<slipfork::DynamicState> lanes = run_as_respond_all(ps);
        const double batched = thread_cpu_seconds() - cpu_clock;
        t_solo = std::min(t_solo, solo);
        t_batch = std::min(t_batch, batched);
        pair_ratios.push_back(solo / batched);
        for (int l = 0; l < batch_lanes; ++l)
          equal = equal && slipfork::divergence(lanes[static_cast<std::size_t>(l)], alone[static_cast<std::size_t>(l)]).empty();
      }
      const double replica_steps = static_cast<double>(batch_lanes) * static_cast<double>(steps);
      std::printf("batch_lanes %d (the reference + %d P+ trains, omega %.6g .. %.6g, k = 1; as respond_all runs them, batches of%s)\n",
                  batch_lanes, batch_lanes - 1, batch_omega_min, batch_omega_max, batching.c_str());
      std::printf("last_batch_list_builds %lld near_refreshes %lld near_pairs_at_end %lld of %lld steps\n", list_builds,
                  near_refreshes, near_pairs, static_cast<long long>(steps));
      std::printf("solo_replica_steps_per_s %.1f\n", replica_steps / t_solo);
      std::printf("batched_replica_steps_per_s %.1f\n", replica_steps / t_batch);
      // w replicas of one k (the reference and w - 1 trains) at each of the
      // task's forks, as respond_all runs a task's forks together (lanes
      // filled across them), against the same replicas alone
      std::printf("batch_forks %s spacing %.6g (the last forks of t0 - %.6g .. t0)\n",
                  batch_forks > 0 ? std::to_string(batch_forks).c_str() : "as_units", batch_fork_spacing,
                  (most_forks - 1) * batch_fork_spacing);
      std::printf("# batch_width replicas_per_fork replica_steps_per_s ratio_to_solo (median of alternated pairs) forks\n");
      bool widths_equal = true;
      for (const int w : batch_widths) {
        if (w < 2) continue;
        std::vector<slipfork::ForkReplicas> work;
        // the w - 1 trains of each fork; its reference, not cached, is run
        // once beside them (a lane of its own, or alone)
        const std::size_t forks = batch_forks > 0 ? static_cast<std::size_t>(batch_forks)
                                                  : slipfork::forks_to_fill({{1, static_cast<std::size_t>(w)}});
        for (std::size_t f = task_forks.size() - forks; f < task_forks.size(); ++f)
          work.push_back({&task_forks[f], lane_pulses(w)});
        // alternated: the replicas alone, then batched; the median of the pairs' ratios
        std::vector<double> ratios;
        double t = 1e300;
        for (int r = 0; r < batch_repeat; ++r) {
          slipfork::ReferenceCache solo_cache, batch_cache;
          cpu_clock = thread_cpu_seconds();
          const auto alone = slipfork::respond_all(work, solo_cache, slipfork::ReplicaMode::Solo);
          const double solo = thread_cpu_seconds() - cpu_clock;
          cpu_clock = thread_cpu_seconds();
          const auto batched = slipfork::respond_all(work, batch_cache);
          const double batch = thread_cpu_seconds() - cpu_clock;
          t = std::min(t, batch);
          ratios.push_back(solo / batch);
          for (std::size_t f = 0; f < work.size(); ++f)
            for (std::size_t n = 0; n < work[f].perturbations.size(); ++n)
              widths_equal = widths_equal && same_response(batched[f][n], alone[f][n]);
        }
        std::sort(ratios.begin(), ratios.end());
        const std::size_t m = ratios.size();
        const double median = m % 2 ? ratios[m / 2] : 0.5 * (ratios[m / 2 - 1] + ratios[m / 2]);
        const double rate = static_cast<double>(w) * static_cast<double>(forks) * static_cast<double>(steps) / t;
        std::printf("batch_width %d %.1f %.2f (spread %.2f %.2f) forks %zu\n", w, rate, median, ratios.front(),
                    ratios.back(), forks);
      }
      equal = equal && widths_equal;
      std::printf("batched_vs_solo_pairs");
      for (const double q : pair_ratios) std::printf(" %.3f", q);
      std::printf("\n");
      std::sort(pair_ratios.begin(), pair_ratios.end());
      const std::size_t n = pair_ratios.size();
      std::printf("batched_vs_solo_spread %.2f %.2f\n", pair_ratios.front(), pair_ratios.back());
      // the median of the alternated pairs' ratios
      std::printf("batched_vs_solo %.2f\n", n % 2 ? pair_ratios[n / 2] : 0.5 * (pair_ratios[n / 2 - 1] + pair_ratios[n / 2]));
      std::printf("batched_equals_solo %s\n", equal ? "yes" : "no");
      std::printf("check_batched_equals_solo %d\n", equal ? 1 : 0);
    }

    const double wall = since(run_clock);
    std::printf("total_seconds %.2f\n", wall);
    // below 100 % the core was shared with other work: the timings are pessimistic
    std::printf("cpu_use_percent %.1f\n", 100 * static_cast<double>(std::clock() - run_cpu) / CLOCKS_PER_SEC / wall);
    std::string cmd = std::string(argv[0]) + " --t0 " + fmt(t0) + " --tau " + fmt(tau) + " --pulses " + fmt(pulses) +
                      " --alpha " + fmt(alpha) + " --every " + std::to_string(every) + " --series-every " +
                      std::to_string(series_every) + " --corr-every " + std::to_string(corr_every) + " --repeat " +
                      std::to_string(repeat) + " --cache-repeat " + std::to_string(cache_repeat) + " --frequencies " + std::to_string(frequencies) + " --n-min " +
                      fmt(n_min) + " --n-max " + fmt(n_max) + (uncached ? "" : " --no-uncached") +
                      " --batch-lanes " + std::to_string(batch_lanes) + " --batch-repeat " + std::to_string(batch_repeat) +
                      " --batch-omega-min " + fmt(batch_omega_min) + " --batch-omega-max " + fmt(batch_omega_max) + (batched_only ? " --batched-only" : "");
    std::string widths;
    for (const int w : batch_widths) widths += (widths.empty() ? "" : ",") + std::to_string(w);
    cmd += " --batch-widths " + widths + " --batch-forks " + std::to_string(batch_forks) + " --batch-fork-spacing " +
           fmt(batch_fork_spacing);
    for (const auto& o : overrides) cmd += " --set " + o;
    std::printf("reproduce: %s\n", cmd.c_str());
    return 0;
  });
}
