// The paper's protocol as job keys: which slips a job selects (nearest to
// slips.times, min/max/stop sizes, count) and where its fork windows lie
// (offsets, from the previous slip or a given time, forks after the slip).
#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "jobs/job.hpp"
#include "jobs/selection.hpp"

using namespace slipfork;

namespace {

// A job whose [slips] and [forks] bodies are given; the rest is fixed.
SweepJob job_with(const std::string& slips, const std::string& forks, double until = 6000) {
  return parse_job("[trajectory]\nfile = \"t.h5\"\nuntil = " + std::to_string(until) + "\n[slips]\n" + slips + "[forks]\n" +
                       forks + "[pulses]\nomega = [3.0]\n[output]\nfile = \"r.h5\"\n",
                   "test job");
}

std::vector<double> starts_of(const std::vector<SlipRecord>& slips) {
  std::vector<double> out;
  for (const auto& s : slips) out.push_back(s.t_start);
  return out;
}

// Feeds slips in order, each followed by a series row at its end; returns
// every slip selected, with the selector's finish() at the end.
std::vector<SlipRecord> select_all(SlipSelector& selector, const std::vector<Slip>& slips) {
  std::vector<SlipRecord> out;
  for (const auto& s : slips) {
    for (const auto& r : selector.slip_ended(s)) out.push_back(r);
    for (const auto& r : selector.reached(s.t_end, std::nullopt)) out.push_back(r);
  }
  for (const auto& r : selector.finish()) out.push_back(r);
  return out;
}

}  // namespace

TEST_CASE("slips.times takes the nearest slip within 0.5, not the first", "[protocol]") {
  // the catalogue of scene `paper` near its first large slip: a micro-slip
  // 0.4 before the large one used to be taken for "4321.3"
  const std::vector<Slip> slips{{4300.0, 4300.2, 1e-4}, {4320.9, 4321.0, 1e-5}, {4321.3, 4448.5, 16.4}, {4460.0, 4460.5, 1e-3}};
  {
    const SweepJob job = job_with("times = [4321.3]\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{4321.3});
  }
  {  // nearer to the micro-slip: the micro-slip
    const SweepJob job = job_with("times = [4320.95]\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{4320.9});
  }
  {  // among the slips passing min_size only
    const SweepJob job = job_with("times = [4320.95]\nmin_size = 1.0\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{4321.3});
  }
  {  // nothing within 0.5: nothing
    const SweepJob job = job_with("times = [4310.0]\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(select_all(selector, slips).empty());
  }
  {  // two times naming the same slip select it once
    const SweepJob job = job_with("times = [4321.3, 4321.4]\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{4321.3});
  }
}

TEST_CASE("a slips.times match is decided as soon as no later slip can be nearer", "[protocol]") {
  const SweepJob job = job_with("times = [100.0]\n", "offsets = [1.0]\n");
  SlipSelector selector(job);
  // a slip before the time is only a candidate: a later one may be nearer
  CHECK(selector.slip_ended({99.7, 99.8, 0.01}).empty());
  CHECK(selector.reached(100.2, std::nullopt).empty());
  // past t + 0.5 but a slip under way since 100.4 may still be nearer
  CHECK(selector.reached(100.6, 100.4).empty());
  CHECK_FALSE(selector.complete());
  // it ends: it starts at 100.4, 0.4 away, further than 99.7 (0.3): the first one wins, decided now
  CHECK(starts_of(selector.slip_ended({100.4, 100.9, 0.02})) == std::vector<double>{99.7});
  CHECK(selector.complete());

  SlipSelector quiet(job);
  CHECK(quiet.slip_ended({99.7, 99.8, 0.01}).empty());
  // past 100.5 with no slip under way: decided by the drive alone
  CHECK(starts_of(quiet.reached(100.55, std::nullopt)) == std::vector<double>{99.7});
}

TEST_CASE("slips.min_size, max_size, stop_size and count select the small slips before a large one", "[protocol]") {
  const std::vector<Slip> slips{{10, 11, 0.001}, {20, 21, 0.05}, {30, 31, 0.5}, {40, 41, 0.03}, {50, 60, 16.0}, {70, 71, 0.04}};
  {
    const SweepJob job = job_with("min_size = 0.01\nmax_size = 1.0\nstop_size = 5.0\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{20, 30, 40});
    CHECK(selector.complete());
  }
  {  // the large slip too when max_size lets it in; nothing after it
    const SweepJob job = job_with("min_size = 0.01\nstop_size = 5.0\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{20, 30, 40, 50});
  }
  {
    const SweepJob job = job_with("min_size = 0.01\ncount = 2\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{20, 30});
  }
  {  // from a time on: the first slip of 0.01 after the loading phase, say
    const SweepJob job = job_with("min_size = 0.01\ncount = 1\nfrom = 25.0\n", "offsets = [1.0]\n");
    SlipSelector selector(job);
    CHECK(starts_of(select_all(selector, slips)) == std::vector<double>{30});
  }
}

TEST_CASE("fork windows: offsets, from the previous slip or a time, capped, and after the slip", "[protocol]") {
  const double dt = 0.005;
  auto times_of = [&](const SweepJob& job, double t_s, double window_start) {
    std::vector<double> out;
    for (const auto step : fork_steps(job, t_s, window_start, dt)) out.push_back(static_cast<double>(step) * dt);
    return out;
  };
  auto close = [](const std::vector<double>& a, const std::vector<double>& b) {
    if (a.size() != b.size()) return false;
    for (std::size_t k = 0; k < a.size(); ++k)
      if (std::fabs(a[k] - b[k]) > 1e-9) return false;
    return true;
  };
  {  // window and spacing: offsets spacing ... window, dropped below t = 0
    const SweepJob job = job_with("", "window = 2.0\nspacing = 0.5\n");
    CHECK(close(times_of(job, 10.0, NAN), {8.0, 8.5, 9.0, 9.5}));
    CHECK(close(times_of(job, 1.2, NAN), {0.2, 0.7}));
    CHECK(std::isnan(fork_window_start(job, 10.0, 5.0)));
  }
  {  // from the previous slip: every spacing from its end up to before t_s, aligned on t_s
    const SweepJob job = job_with("", "from = \"previous_slip\"\nspacing = 1.0\n");
    const double start = fork_window_start(job, 10.0, 6.5);
    CHECK(start == 6.5);
    CHECK(close(times_of(job, 10.0, start), {7.0, 8.0, 9.0}));
    // a window start on the grid is inside it
    CHECK(close(times_of(job, 10.0, 7.0), {7.0, 8.0, 9.0}));
  }
  {  // capped by forks.window
    const SweepJob job = job_with("", "from = \"previous_slip\"\nspacing = 1.0\nwindow = 2.0\n");
    const double start = fork_window_start(job, 10.0, 3.0);
    CHECK(start == 8.0);
    CHECK(close(times_of(job, 10.0, start), {8.0, 9.0}));
  }
  {  // from a given time
    const SweepJob job = job_with("", "from = 95.0\nspacing = 2.5\n");
    CHECK(close(times_of(job, 100.0, fork_window_start(job, 100.0, 0.0)), {95.0, 97.5}));
  }
  {  // after the slip: t_s, t_s + spacing, ..., t_s + after, not past until
    const SweepJob job = job_with("", "from = \"previous_slip\"\nspacing = 1.0\nafter = 2.0\n", 11.5);
    CHECK(close(times_of(job, 10.0, 8.0), {8.0, 9.0, 10.0, 11.0}));
    const SweepJob longer = job_with("", "from = \"previous_slip\"\nspacing = 1.0\nafter = 2.0\n");
    CHECK(close(times_of(longer, 10.0, 8.0), {8.0, 9.0, 10.0, 11.0, 12.0}));
  }
}

TEST_CASE("the window of a previous_slip fork set starts at the end of the previous slip of previous_min_size", "[protocol]") {
  const std::vector<Slip> slips{{10, 11, 0.2}, {20, 21, 0.001}, {30, 31, 0.3}};
  {
    const SweepJob job = job_with("min_size = 0.1\n", "from = \"previous_slip\"\nspacing = 1.0\nprevious_min_size = 0.1\n");
    SlipSelector selector(job);
    const auto selected = select_all(selector, slips);
    REQUIRE(selected.size() == 2);
    CHECK(selected[0].window_start == 0.0);   // no slip before: the start of the trajectory
    CHECK(selected[1].window_start == 11.0);  // the micro-slip at 20 does not bound it
    CHECK(selected[1].index == 2);            // the catalogue index counts every slip
  }
  {  // any slip bounds it by default
    const SweepJob job = job_with("min_size = 0.1\n", "from = \"previous_slip\"\nspacing = 1.0\n");
    SlipSelector selector(job);
    const auto selected = select_all(selector, slips);
    REQUIRE(selected.size() == 2);
    CHECK(selected[1].window_start == 21.0);
  }
}

TEST_CASE("jobs/examples/demo.toml is the built-in demo word for word", "[protocol]") {
  std::ifstream in(std::string(SLIPFORK_SOURCE_DIR) + "/jobs/examples/demo.toml");
  REQUIRE(in);
  std::stringstream text;
  text << in.rdbuf();
  CHECK(text.str() == demo_job_text());
  // the demo forks the small slips with the paper's protocol and amplitudes
  const SweepJob demo = demo_job();
  CHECK(demo.window_start == SweepJob::WindowStart::PreviousSlip);
  CHECK(demo.alphas == std::vector<double>{0.02});
  CHECK(demo.tau == 10.0);
  CHECK(demo.beta == 0.2);
}

TEST_CASE("the protocol keys refuse bad values naming the key", "[protocol]") {
  const std::vector<std::pair<std::string, std::string>> cases{
      {"from = \"yesterday\"\nspacing = 1.0\n", "forks.from"},
      {"from = \"previous_slip\"\n", "forks.spacing"},
      {"from = \"previous_slip\"\noffsets = [1.0]\nspacing = 1.0\n", "forks.from"},
      {"offsets = [1.0]\nprevious_min_size = 0.1\n", "forks.previous_min_size"},
      {"offsets = [1.0]\nafter = 2.0\n", "forks.after"},
      {"from = -1.0\nspacing = 1.0\n", "forks.from"},
      {"from = \"previous_slip\"\nspacing = 1.0\nwindow = 0.5\n", "forks.window"},
  };
  for (const auto& [forks, key] : cases) {
    INFO(forks);
    try {
      job_with("", forks);
      FAIL("accepted");
    } catch (const InputError& e) {
      CHECK(std::string(e.what()).find(key) != std::string::npos);
    }
  }
  CHECK_THROWS_WITH(job_with("min_size = 1.0\nmax_size = 0.5\n", "offsets = [1.0]\n"), Catch::Contains("slips.max_size"));
  CHECK_THROWS_WITH(parse_job("[trajectory]\nfile = \"t.h5\"\nuntil = 10.0\n[forks]\noffsets = [1.0]\n[reduce]\nrule = \"last\"\n"
                              "[pulses]\nomega = [1.0]\n[output]\nfile = \"r.h5\"\n",
                              "job"),
                    Catch::Contains("reduce.rule"));
  // a job of relaxation replicas only needs no [pulses]; a job with neither is refused
  const SweepJob relax_only =
      parse_job("[trajectory]\nfile = \"t.h5\"\nuntil = 10.0\n[forks]\noffsets = [1.0]\n[relax]\nwindow = 5.0\nevery = 4\n"
                "[output]\nfile = \"r.h5\"\n",
                "job");
  REQUIRE(relax_only.relax.has_value());
  CHECK(relax_only.relax->window == 5.0);
  CHECK(relax_only.relax->every == 4);
  CHECK(replicas_per_fork(relax_only) == 1);
  CHECK_THROWS_WITH(parse_job("[trajectory]\nfile = \"t.h5\"\nuntil = 10.0\n[forks]\noffsets = [1.0]\n[output]\nfile = \"r.h5\"\n", "job"),
                    Catch::Contains("[pulses]"));
}

// ---------------------------------------------------------------------------
// The protocol end to end: forks from the previous slip and after it,
// relaxation replicas beside perturbed ones, their reductions, and the same
// bytes whatever the rank count.

#include "analysis/spectrum.hpp"
#include "storage/trajectory_file.hpp"
#include "scenes.hpp"
#include "sweep_helpers.hpp"

using namespace slipfork::testing;

namespace {

JobSpec protocol_job() {
  JobSpec j;
  j.forks = "from = \"previous_slip\"\nspacing = 0.5\nwindow = 3.0\nafter = 1.0\n";
  j.pulses = "omega = [3.0, 30.0]\nkinds = [\"P+\"]\nalpha = [0.02]\ntau = 2.0\n";
  j.extra = "[relax]\nwindow = 2.0\nevery = 10\n";
  return j;
}

struct Outputs {
  std::string table, profiles, spectra, spectra_at, resonance, resonance_curve, status;
  ResultsContent content;
};

Outputs run_protocol(const JobSpec& job, int np, const std::string& name) {
  const fs::path dir = scratch_dir(name);
  write_text(dir / "job.toml", job.text());
  const Outcome s = sweep_in(dir, np);
  INFO("np " << np << "\n" << s.err);
  REQUIRE(s.code == 0);
  Outputs o;
  auto out = [&](const std::string& args) {
    const Outcome r = slipfork_in(dir, args);
    INFO(args << ": " << r.err);
    REQUIRE(r.code == 0);
    return r.out;
  };
  o.table = out("table results.h5");
  o.profiles = out("table --profiles results.h5");
  o.spectra = out("spectra results.h5");
  o.spectra_at = out("spectra --omega 3.0 results.h5");
  {  // a frequency above the spectra's range: exit 2 naming the flag, and no partial CSV
    const Outcome bad = slipfork_in(dir, "spectra --omega 1e6 results.h5");
    CHECK(bad.code == 2);
    CHECK(bad.err.find("--omega: omega = 1000000 is outside the spectrum's range") != std::string::npos);
    CHECK(bad.out.empty());
  }
  o.resonance = out("resonance results.h5");
  o.resonance_curve = out("resonance --curve results.h5");
  o.status = out("status results.h5");
  o.content = read_results((dir / "results.h5").string());
  // run again: everything is done, nothing is recomputed
  const Outcome again = sweep_in(dir, np);
  REQUIRE(again.code == 0);
  const ResultsContent after = read_results((dir / "results.h5").string());
  CHECK(after.results.size() == o.content.results.size());
  CHECK(after.relaxations.size() == o.content.relaxations.size());
  fs::remove_all(dir);
  return o;
}

}  // namespace

TEST_CASE("a protocol sweep: windows from the previous slip, forks after it, relaxation replicas and their spectra", "[protocol][sweep]") {
  const JobSpec job = protocol_job();
  const Outputs p1 = run_protocol(job, 0, "protocol_p1");
  const Outputs p2 = run_protocol(job, 2, "protocol_p2");
  // the same bytes from 1 and 2 processes
  CHECK(p2.table == p1.table);
  CHECK(p2.profiles == p1.profiles);
  CHECK(p2.spectra == p1.spectra);
  CHECK(p2.resonance == p1.resonance);

  const ResultsContent& c = p1.content;
  const SweepJob parsed = parse_job(c.job_text, c.job_origin);
  const double dt = c.dt;
  REQUIRE(c.slips.size() == 2);
  std::size_t forks = 0, after_slip = 0;
  for (const auto& s : c.slips) {
    const auto steps = fork_steps(parsed, s.t_start, s.window_start, dt);
    forks += steps.size();
    for (const auto step : steps) after_slip += static_cast<double>(step) * dt >= s.t_start;
    // the window starts at the end of the slip before (or 0), capped at 3
    CHECK(s.window_start >= s.t_start - 3.0 - 1e-9);
    CHECK(s.window_start <= s.t_start);
  }
  CHECK(after_slip > 0);
  // every fork time has its 2 perturbed replicas and its relaxation replica
  CHECK(c.results.size() == 2 * forks);
  REQUIRE(c.relaxations.size() == forks);
  for (const auto& r : c.relaxations) {
    REQUIRE(r.C.size() == 41);  // lags 0, 10 dt, ..., 2.0
    CHECK(r.C.front() == 1.0);
    CHECK(r.lag.back() == Approx(2.0).epsilon(1e-12));
  }
  // every perturbed replica stores its layer profile; response = dx / norm
  for (const auto& r : c.results) {
    CHECK_FALSE(r.layers.empty());
    CHECK(r.norm == Approx(0.02));  // alpha P0
  }
  // and every row who computed it, from 1 process and from 2
  const std::string ours = "slipfork " + code_version() + " on ";
  for (const ResultsContent* content : {&p1.content, &p2.content}) {
    for (const auto& r : content->results) CHECK(r.computed_by.rfind(ours, 0) == 0);
    for (const auto& r : content->relaxations) CHECK(r.computed_by.rfind(ours, 0) == 0);
  }
  const StatusNumbers st = parse_status(p1.status);
  CHECK(st.tasks_expected == static_cast<long>(forks));
  CHECK(st.tasks_done == st.tasks_expected);
  CHECK(st.replicas_done == static_cast<long>(3 * forks));
  CHECK(st.pending == 0);

  // spectra: one block of M / 2 + 1 frequencies per relaxation replica (M = 4 x 41), or one row at --omega
  const auto spectra = lines_of(p1.spectra);
  CHECK(spectra.front() == "slip,t,omega,psd");
  CHECK(spectra.size() == 1 + forks * (4 * 41 / 2 + 1));
  const auto at = lines_of(p1.spectra_at);
  CHECK(at.size() == 1 + forks);
  {  // the values are the spectrum of the stored correlation
    const RelaxResult& first = c.relaxations.front();
    const Spectrum s = correlation_spectrum(first.C, static_cast<double>(first.every) * dt);
    bool found = false;
    for (std::size_t k = 1; k < at.size(); ++k) {
      const auto f = fields_of(at[k]);
      if (std::stoll(f[0]) == first.slip && std::stod(f[1]) == Approx(first.t).margin(1e-9)) {
        CHECK(std::stod(f[3]) == Approx(psd_at(s, 3.0)).epsilon(1e-9));
        found = true;
      }
    }
    CHECK(found);
  }

  // profiles: one row per stored layer
  std::size_t layers = 0;
  for (const auto& r : c.results) layers += r.layers.size();
  CHECK(lines_of(p1.profiles).size() == 1 + layers);
  CHECK(lines_of(p1.profiles).front() == "slip,kind,shape,alpha,omega,t,z,dx,response");

  // resonance: a row per slip x kind x shape x alpha, over the forks before each slip
  const auto resonance = lines_of(p1.resonance);
  CHECK(resonance.front().rfind("slip,kind,shape,alpha,omega_tr,omega_tr_err,peak_response,peak_to_background", 0) == 0);
  CHECK(resonance.size() == 1 + c.slips.size());
  for (std::size_t k = 1; k < resonance.size(); ++k) {
    const auto f = fields_of(resonance[k]);
    REQUIRE(f.size() == 11);
    // two frequencies are too few to place a peak: said, not invented
    CHECK(f[4].empty());
    CHECK_FALSE(f[10].empty());
  }
  const auto curve = lines_of(p1.resonance_curve);
  CHECK(curve.front() == "slip,kind,shape,alpha,omega,mean_response,sem,forks");
  CHECK(curve.size() == 1 + 2 * c.slips.size());
}

TEST_CASE("a sweep of relaxation replicas only needs no pulses section", "[protocol][sweep]") {
  JobSpec job;
  job.pulses.reset();
  job.forks = "window = 1.0\nspacing = 0.5\n";
  job.extra = "[relax]\nwindow = 1.0\nevery = 20\n";
  const fs::path dir = scratch_dir("protocol_relax_only");
  write_text(dir / "job.toml", job.text());
  const Outcome s = sweep_in(dir);
  INFO(s.err);
  REQUIRE(s.code == 0);
  const ResultsContent c = read_results((dir / "results.h5").string());
  CHECK(c.results.empty());
  CHECK(c.relaxations.size() >= 3);  // 2 slips, 2 forks each unless before t = 0
  CHECK(lines_of(s.out) == std::vector<std::string>{"slip,t_s,size,kind,shape,alpha,omega,dt_a,note"});
  {  // relax.window off the step grid is refused before anything is written
    const fs::path d2 = scratch_dir("protocol_relax_bad");
    JobSpec bad = job;
    bad.extra = "[relax]\nwindow = 1.0012\n";
    write_text(d2 / "job.toml", bad.text());
    const Outcome b = sweep_in(d2);
    CHECK(b.code == 2);
    CHECK(b.err.find("relax.window") != std::string::npos);
    CHECK(h5_files_in(d2).empty());
    fs::remove_all(d2);
  }
  fs::remove_all(dir);
}

TEST_CASE("a sweep prints its size before it starts, and --dry-run creates nothing", "[protocol][sweep]") {
  JobSpec job = protocol_job();
  job.pulses = "omega = [3.0, 30.0]\nkinds = [\"P+\", \"P-\"]\nalpha = [0.02, 0.08]\ntau = 2.0\n";
  const fs::path dir = scratch_dir("protocol_dry_run");
  write_text(dir / "job.toml", job.text());
  const Outcome dry = slipfork_in(dir, "sweep job.toml --dry-run");
  INFO(dry.err);
  CHECK(dry.code == 0);
  CHECK(dry.out.empty());
  // 2 omegas x 2 kinds x 2 alphas + 1 relaxation; at most 3 / 0.5 = 6 forks before and 3 from t_s on
  CHECK(dry.err.find("9 replicas per fork (2 frequencies x 2 kinds x 1 shapes x 2 alphas + 1 relaxation)") != std::string::npos);
  CHECK(dry.err.find("at most 9 forks per slip x 2 slips") != std::string::npos);
  CHECK(dry.err.find("pulses.alpha = 0.08 is outside the linear regime") != std::string::npos);
  CHECK(h5_files_in(dir).empty());
  CHECK_FALSE(fs::exists(dir / "results.h5.lock"));
  // the real run prints the same size first
  const Outcome run = sweep_in(dir);
  REQUIRE(run.code == 0);
  CHECK(run.err.rfind(dry.err.substr(0, dry.err.find('\n')), 0) != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("failure messages and provenance round-trip through the results file, newlines and all", "[protocol]") {
  const fs::path dir = scratch_dir("protocol_messages");
  const std::string path = (dir / "r.h5").string();
  const std::vector<FailedTask> failed{{0, 1, 100, "first line\nsecond line, with a comma\n"}, {0, 2, 200, ""}, {0, 3, 300, "\n\n"}};
  ReplicaResult a, b;
  a.slip = 1, a.fork_step = 100, a.computed_by = "slipfork 0.1.0 on node-a";
  b.slip = 1, b.fork_step = 104, b.computed_by = "slipfork 0.1.0 on node-b\n(a host name is text too)";
  RelaxResult relax;
  relax.slip = 1, relax.fork_step = 100, relax.lag = {0.0, 0.05}, relax.C = {1.0, 0.5}, relax.computed_by = a.computed_by;
  write_results(path, false, "job", "origin", {{"", 1, "traj.h5", 0.005}}, {}, {a}, {}, failed);
  write_results(path, true, "job", "origin", {{"", 1, "traj.h5", 0.005}}, {}, {b, ReplicaResult{}}, {relax}, failed);
  const ResultsContent c = read_results(path);
  REQUIRE(c.failed.size() == failed.size());
  for (std::size_t k = 0; k < failed.size(); ++k) CHECK(c.failed[k].message == failed[k].message);
  REQUIRE(c.results.size() == 3);
  CHECK(c.results[0].computed_by == a.computed_by);
  CHECK(c.results[1].computed_by == b.computed_by);
  CHECK(c.results[2].computed_by.empty());  // not recorded
  REQUIRE(c.relaxations.size() == 1);
  CHECK(c.relaxations[0].computed_by == a.computed_by);
  fs::remove_all(dir);
}

TEST_CASE("a job resumed where std::pow rounds an omega differently by an ulp adopts the stored omega", "[protocol]") {
  std::vector<double> omegas{0.6283185307179586, 1.0, 3.0};
  const std::vector<double> stored{std::nextafter(0.6283185307179586, 1.0), 2.9999999, 1.0};
  adopt_stored_omegas(omegas, stored);
  CHECK(omegas[0] == stored[0]);  // one ulp apart: the stored value
  CHECK(omegas[1] == 1.0);
  CHECK(omegas[2] == 3.0);        // 3e-8 relative: another frequency
}

TEST_CASE("a resumed sweep matches stored replicas whose omegas differ by an ulp, and computes none again", "[protocol][sweep]") {
  const JobSpec job;  // omegas from pulses.pulses (std::pow)
  const fs::path dir = scratch_dir("protocol_ulp");
  write_text(dir / "job.toml", job.text());
  REQUIRE(sweep_in(dir).code == 0);
  const std::string path = (dir / "results.h5").string();
  ResultsContent c = read_results(path);
  // the same results as another C library would have keyed them: every omega one ulp up
  for (auto& r : c.results) r.pulse.omega = std::nextafter(r.pulse.omega, 1e300);
  fs::remove(path);
  write_results(path, false, c.job_text, c.job_origin, c.trajectories, c.slips, c.results, c.relaxations, c.failed);
  const std::string table = slipfork_in(dir, "table results.h5").out;
  const Outcome again = sweep_in(dir);
  INFO(again.err);
  REQUIRE(again.code == 0);
  const ResultsContent after = read_results(path);
  CHECK(after.results.size() == c.results.size());  // nothing recomputed
  CHECK(slipfork_in(dir, "table results.h5").out == table);
  fs::remove_all(dir);
}
