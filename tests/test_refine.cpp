// forks.refine end to end: the coarse grid, then bisection of the interval
// each curve's advance time is interpolated in. The dense grid's advance
// time within TOL from a third of its replicas or fewer, under both rules;
// the same results at 1 and 2 ranks; a sweep resumed from any stored prefix,
// or killed and resumed, equals the uninterrupted one; bad values refused.
#include <catch2/catch.hpp>

#include "analysis/resonance.hpp"

#include <algorithm>
#include <cstdio>
#include <set>

#include "jobs/job.hpp"
#include "storage/results_file.hpp"
#include "scenes.hpp"
#include "sweep_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

constexpr double kTol = 0.0625;

// Short replicas (tau = 1) of one sigma+ and one P- pulse: responses smooth
// in the fork time at the 0.06 scale (with tau = 4 the 200-grain fault's own
// fluctuations make them rough there, and no grid finer than them agrees with
// another). Slip 4 (t_s = 55, size 5.3e-4) is the one with crossings: sigma+
// reaches 0.8 of its size first 3.98 before it; P- stays above 0.397 of it
// from 0.9 before it.
JobSpec refine_job(const std::string& forks, double beta, const std::string& rule) {
  JobSpec j;
  j.forks = forks;
  j.pulses = "omega = [6.283185307179586]\nkinds = [\"sigma+\", \"P-\"]\nshapes = [\"single\"]\nalpha = [0.05]\ntau = 1.0\n";
  j.reduce = "beta = " + std::to_string(beta) + "\nrule = \"" + rule + "\"\n";
  return j;
}
const std::string kCoarse = "window = 4.0\nspacing = 0.5\nrefine = 0.0625\n";
const std::string kDense = "window = 4.0\nspacing = 0.0625\n";

struct Run {
  std::string table, curves;
  ResultsContent content;
};

Run read_run(const fs::path& dir, const std::string& table_args = "") {
  Run r;
  const Outcome t = slipfork_in(dir, "table " + table_args + "results.h5");
  INFO(t.err);
  REQUIRE(t.code == 0);
  r.table = t.out;
  r.curves = slipfork_in(dir, "table --curves results.h5").out;
  r.content = read_results((dir / "results.h5").string());
  return r;
}

// Resumes the sweep in `dir` with np ranks; its table, curves and rows must be `whole`'s.
void check_resumed_equals(const fs::path& dir, int np, const Run& whole) {
  const Outcome s = sweep_in(dir, np);
  INFO(s.err);
  REQUIRE(s.code == 0);
  const Run resumed = read_run(dir);
  CHECK(resumed.table == whole.table);
  CHECK(resumed.curves == whole.curves);
  check_same_rows(whole.content, resumed.content);
}

// A complete sweep in `dir` (made fresh) with np ranks (0: one process, no mpirun).
Run sweep_fresh(const fs::path& dir, const JobSpec& job, int np) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  write_text(dir / "job.toml", job.text());
  const Outcome s = sweep_in(dir, np);
  INFO("np " << np << "\n" << s.err);
  REQUIRE(s.code == 0);
  Run r = read_run(dir);
  CHECK(s.out == r.table);
  return r;
}

// slip,kind -> (dt_a, note) of a table.
std::map<std::string, std::pair<std::string, std::string>> advance_times(const std::string& table) {
  std::map<std::string, std::pair<std::string, std::string>> out;
  const auto lines = lines_of(table);
  for (std::size_t k = 1; k < lines.size(); ++k) {
    const auto f = fields_of(lines[k]);
    REQUIRE(f.size() == 9);
    out[f[0] + "," + f[3]] = {f[7], f[8]};
  }
  return out;
}


std::set<std::int64_t> fork_steps_of(const ResultsContent& c, std::int64_t slip) {
  std::set<std::int64_t> s;
  for (const auto& r : c.results)
    if (r.slip == slip) s.insert(r.fork_step);
  return s;
}

}  // namespace

TEST_CASE("forks.refine gives the dense grid's advance time within TOL from at least 3x fewer replicas, under both rules",
          "[refine][sweep]") {
  const fs::path base = scratch_dir("refine_dense");
  // the dense grid (spacing = TOL) once; its table read at each rule's beta
  const Run dense = sweep_fresh(base / "dense", refine_job(kDense, 0.8, "first"), 0);
  struct Case {
    double beta;
    std::string rule, curve;  // the curve with a crossing
  };
  for (const Case& c : {Case{0.8, "first", "4,sigma+"}, Case{0.397, "stay", "4,P-"}}) {
    INFO("rule " << c.rule << ", beta " << c.beta);
    const Run refined = sweep_fresh(base / c.rule, refine_job(kCoarse, c.beta, c.rule), 0);
    char args[64];
    std::snprintf(args, sizeof args, "--beta %g --rule %s ", c.beta, c.rule.c_str());
    const auto want = advance_times(read_run(base / "dense", args).table);
    const auto got = advance_times(refined.table);
    REQUIRE(got.size() == want.size());
    std::size_t compared = 0;
    for (const auto& [curve, w] : want) {
      INFO(curve << ": dense " << w.first << " (" << w.second << "), refined " << got.at(curve).first << " ("
                 << got.at(curve).second << ")");
      const auto& g = got.at(curve);
      if (w.first.empty() || g.first.empty()) {
        CHECK(curve != c.curve);
        continue;
      }
      CHECK(std::fabs(std::stod(g.first) - std::stod(w.first)) < kTol);
      ++compared;
    }
    CHECK(compared >= 1);
    const std::size_t dense_n = dense.content.results.size(), refined_n = refined.content.results.size();
    WARN("rule " << c.rule << " beta " << c.beta << ": " << refined_n << " replicas refined against " << dense_n
                 << " on the dense grid; dt_a " << got.at(c.curve).first << " against " << want.at(c.curve).first);
    CHECK(3 * refined_n <= dense_n);
    // refined forks were added (only where the crossing is, in its coarse interval)
    const auto grid = fork_steps_of(sweep_fresh(base / "grid", refine_job("window = 4.0\nspacing = 0.5\n", c.beta, c.rule), 0).content, 4);
    const auto all = fork_steps_of(refined.content, 4);
    CHECK(all.size() > grid.size());
    for (const auto step : grid) CHECK(all.count(step) == 1);
    // run again: complete, nothing computed
    const Outcome again = sweep_in(base / c.rule, 0);
    REQUIRE(again.code == 0);
    CHECK(again.out == refined.table);
    CHECK(read_results((base / c.rule / "results.h5").string()).results.size() == refined_n);
  }
  fs::remove_all(base);
}

TEST_CASE("a refined sweep stores the same replicas and tables at 1 and 2 ranks", "[refine][sweep]") {
  const fs::path base = scratch_dir("refine_ranks");
  for (const auto& [beta, rule] : {std::pair{0.8, "first"}, std::pair{0.397, "stay"}}) {
    INFO(rule);
    const JobSpec job = refine_job(kCoarse, beta, rule);
    const Run p1 = sweep_fresh(base / "p1", job, 0);
    const Run p2 = sweep_fresh(base / "p2", job, 2);
    CHECK(p2.table == p1.table);
    CHECK(p2.curves == p1.curves);
    check_same_rows(p1.content, p2.content);
  }
  fs::remove_all(base);
}

TEST_CASE("a refined sweep resumed from any stored prefix, or killed and resumed, equals the uninterrupted one", "[refine][sweep]") {
  const fs::path base = scratch_dir("refine_resume");
  const JobSpec job = refine_job(kCoarse, 0.397, "stay");
  const Run whole = sweep_fresh(base / "whole", job, 0);
  // the rows in the order they were written, one task (slip, fork step) after another
  const auto& rows = whole.content.results;
  std::vector<std::size_t> ends;  // row counts at task boundaries
  for (std::size_t k = 1; k <= rows.size(); ++k)
    if (k == rows.size() || rows[k].slip != rows[k - 1].slip || rows[k].fork_step != rows[k - 1].fork_step) ends.push_back(k);
  REQUIRE(ends.size() > 9);  // 9 grid forks, then the bisection
  {  // interrupted after 0, a few, all grid forks, mid-bisection, all but the last task
    std::set<std::size_t> cuts{0, ends[2], ends[8], ends[ends.size() - 3], ends[ends.size() - 2]};
    for (const std::size_t cut : cuts) {
      INFO("resumed after " << cut << " of " << rows.size() << " rows");
      const fs::path dir = base / ("cut_" + std::to_string(cut));
      fs::create_directories(dir);
      fs::copy(base / "whole" / "traj.h5", dir / "traj.h5");
      if (fs::exists(base / "whole" / "traj.h5.seg"))
        fs::copy(base / "whole" / "traj.h5.seg", dir / "traj.h5.seg", fs::copy_options::recursive);
      write_text(dir / "job.toml", job.text());
      const std::vector<ReplicaResult> prefix(rows.begin(), rows.begin() + static_cast<std::ptrdiff_t>(cut));
      write_results((dir / "results.h5").string(), false, whole.content.job_text, whole.content.job_origin, whole.content.trajectories,
                    whole.content.slips, prefix, {}, {});
      check_resumed_equals(dir, cut % 2 == 0 ? 0 : 2, whole);
    }
  }
  {  // SIGKILL mid-sweep, resumed with another rank count
    // Each try from an empty directory, the kill time lowered until a kill lands before the
    // sweep has stored every row (the results reach the file in a few large writes, so which
    // stage it lands in varies; the states inside the bisection are the stored-prefix cuts above).
    const fs::path dir = base / "killed";
    bool killed = false;
    double delay = 1.0;
    std::string tries;
    for (int attempt = 0; attempt < 10 && !killed; ++attempt) {
      fs::remove_all(dir);
      fs::create_directories(dir);
      write_text(dir / "job.toml", job.text());
      const int code = sweep_killed_after(dir, 2, delay);
      const std::size_t done = fs::exists(dir / "results.h5") ? read_results((dir / "results.h5").string()).results.size() : 0;
      tries += "after " + std::to_string(delay) + " s: exit " + std::to_string(code) + ", " + std::to_string(done) + " rows; ";
      killed = code == 137 && done < rows.size();
      delay *= 0.7;
    }
    INFO(tries << "(of " << rows.size() << " rows)");
    REQUIRE(killed);
    check_resumed_equals(dir, 0, whole);
  }
  fs::remove_all(base);
}

TEST_CASE("forks.refine refuses values that are not a positive number, naming the key, exit 2", "[refine][sweep]") {
  for (const std::string bad : {"0", "-0.5", "\"fine\"", "inf", "[0.1]"}) {
    INFO(bad);
    CHECK_THROWS_WITH(parse_job(refine_job("window = 4.0\nspacing = 0.5\nrefine = " + bad + "\n", 0.2, "first").text(), "job"),
                      Catch::Contains("forks.refine"));
  }
  {  // it refines perturbed replicas: a job of relaxation replicas only is refused
    JobSpec j = refine_job(kCoarse, 0.2, "first");
    j.pulses.reset();
    j.extra = "[relax]\nwindow = 1.0\n";
    CHECK_THROWS_WITH(parse_job(j.text(), "job"), Catch::Contains("forks.refine"));
  }
  CHECK(*parse_job(refine_job(kCoarse, 0.2, "first").text(), "job").refine == kTol);
  CHECK_FALSE(parse_job(refine_job(kDense, 0.2, "first").text(), "job").refine.has_value());
  // end to end: exit 2, one line naming the file and the key, nothing created
  const fs::path dir = scratch_dir("refine_bad");
  write_text(dir / "job.toml", refine_job("window = 4.0\nspacing = 0.5\nrefine = 0\n", 0.2, "first").text());
  const Outcome s = sweep_in(dir, 0);
  CHECK(s.code == 2);
  CHECK(s.err.find("job.toml: key 'forks.refine' must be > 0") != std::string::npos);
  CHECK(std::count(s.err.begin(), s.err.end(), '\n') == 1);
  CHECK(h5_files_in(dir).empty());
  fs::remove_all(dir);
}

TEST_CASE("pulses.refine adds frequencies at every fork, the same at 1 and 2 ranks, and refuses bad values", "[refine][sweep]") {
  const fs::path base = scratch_dir("refine_frequencies");
  JobSpec job;
  job.pulses = "omega = [1.0, 2.5, 6.3, 16.0, 40.0]\nkinds = [\"P+\"]\nalpha = [0.02]\ntau = 1.0\nrefine = 0.05\n";
  const Run p1 = sweep_fresh(base / "p1", job, 0);
  const Run p2 = sweep_fresh(base / "p2", job, 2);
  CHECK(p2.table == p1.table);
  check_same_rows(p1.content, p2.content);
  const Outcome r1 = slipfork_in(base / "p1", "resonance results.h5"), r2 = slipfork_in(base / "p2", "resonance results.h5");
  CHECK(r1.out == r2.out);
  // each slip: every frequency at every fork time, and the bisection stopped (the stored
  // responses ask for no further frequency); at least one slip gained frequencies
  const SweepJob parsed = parse_job(job.text(), "job");
  std::size_t refined = 0;
  for (const auto& slip : p1.content.slips) {
    INFO("slip " << slip.index);
    std::map<double, std::map<std::int64_t, double>> by_omega;
    for (const auto& r : p1.content.results)
      if (r.slip == slip.index && r.t <= slip.t_start) by_omega[r.pulse.omega][r.fork_step] = r.response;
    if (by_omega.empty()) continue;
    std::vector<double> omegas;
    for (const auto& [omega, forks] : by_omega) {
      omegas.push_back(omega);
      CHECK(forks.size() == by_omega.begin()->second.size());
    }
    std::vector<std::vector<double>> responses;
    for (const auto& [step, value] : by_omega.begin()->second) {
      std::vector<double> row;
      for (const auto& [omega, forks] : by_omega) row.push_back(forks.count(step) ? forks.at(step) : NAN);
      responses.push_back(row);
    }
    CHECK(refinement_frequencies(omegas, responses, 0.05).empty());
    refined += omegas.size() > parsed.omegas.size();
  }
  CHECK(refined > 0);
  for (const std::string bad : {"0", "1", "-0.1", "\"fine\""}) {
    JobSpec j = job;
    j.pulses = "omega = [1.0, 2.5, 6.3]\nrefine = " + bad + "\n";
    CHECK_THROWS_WITH(parse_job(j.text(), "job"), Catch::Contains("pulses.refine"));
  }
  fs::remove_all(base);
}
