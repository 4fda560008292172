// Exactness: a resumed run equals the uninterrupted one bit for bit, and
// damaged files are detected.
#include <catch2/catch.hpp>

#include <hdf5.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "engine/prepare.hpp"
#include "storage/snapshot.hpp"
#include "storage/trajectory_file.hpp"
#include "jobs/commands.hpp"
#include "scenes.hpp"
#include "trajectory_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

// The state after writing it to a trajectory file and reading it back.
DynamicState through_file(const Engine& engine, const fs::path& path) {
  fs::remove(path);
  TrajectoryHeader header{engine.config(), to_toml(engine.config()), kTrajectoryFormatVersion, code_version(), 1, 1};
  Series rows;
  rows.record(engine);
  TrajectoryFile::create(path.string(), header, engine.geometry(), rows, engine.capture());
  return TrajectoryFile(path.string()).snapshot(engine.step_count());
}

}  // namespace

TEST_CASE("a resumed engine equals the uninterrupted run bit for bit at every kind of cut", "[exactness]") {
  // A thin skin makes rebuilds frequent enough to cut next to one. The fixed
  // bottom: this scene slips within the 4000 steps (with a loaded one it
  // sticks that long; tests/test_loaded_bottom.cpp resumes it).
  auto overrides = small_scene_overrides();
  overrides.push_back("neighbour.skin=0.01");
  overrides.push_back("plates.bottom=fixed");
  const Config config = load_config("", overrides);
  Engine reference = prepare(config);
  const SceneGeometry geometry = reference.geometry();
  const std::int64_t end = 4000;

  // Cut points: the first step, right after a neighbour rebuild, right
  // before one, in the middle of a slip, and the step after that.
  struct Cut {
    std::string why;
    DynamicState state;
  };
  std::vector<Cut> cuts;
  cuts.push_back({"at step 0", reference.capture()});
  DynamicState previous = reference.capture();
  bool have_rebuild = false, have_slip = false;
  while (reference.step_count() < end) {
    const auto builds = reference.neighbours().builds();
    reference.step();
    if (reference.neighbours().builds() != builds && !have_rebuild && reference.step_count() > 10) {
      cuts.push_back({"right after a rebuild", reference.capture()});
      cuts.push_back({"right before a rebuild", previous});
      have_rebuild = true;
    }
    if (!have_slip && reference.plate().VX > config.slips.threshold && reference.step_count() > 100) {
      cuts.push_back({"mid-slip", reference.capture()});
      have_slip = true;
    }
    if (reference.step_count() == 1777) cuts.push_back({"at an arbitrary step", reference.capture()});
    previous = reference.capture();
  }
  INFO("builds " << reference.neighbours().builds() << " X " << reference.plate().X);
  REQUIRE(have_rebuild);
  REQUIRE(have_slip);
  const DynamicState final_state = reference.capture();

  const fs::path dir = scratch_dir("resume");
  for (const Cut& cut : cuts) {
    SECTION("cut " + cut.why) {
      Engine resumed(config, geometry);
      resumed.restore(cut.state);
      resumed.run_steps(end - resumed.step_count());
      const std::string report = divergence(resumed.capture(), final_state);
      INFO("cut " << cut.why << " at step " << cut.state.step << ":\n" << report);
      CHECK(report.empty());

      // the same through a trajectory file
      Engine original(config, geometry);
      original.restore(cut.state);
      Engine from_file(config, geometry);
      from_file.restore(through_file(original, dir / "cut.h5"));
      from_file.run_steps(end - from_file.step_count());
      const std::string file_report = divergence(from_file.capture(), final_state);
      INFO("through the file:\n" << file_report);
      CHECK(file_report.empty());
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("slipfork run resumed from its file equals an uninterrupted run", "[exactness]") {
  const std::string bottom = GENERATE(as<std::string>{}, "fixed", "loaded");
  INFO("plates.bottom = " << bottom);
  const fs::path dir = scratch_dir("run_resume_" + bottom);
  auto base = small_scene_overrides();
  base.push_back("plates.bottom=" + bottom);
  RunOptions whole{"", base, 20.0, (dir / "whole.h5").string(), 2.5, 10};
  REQUIRE(run_command(whole) == 0);
  RunOptions first = whole;
  first.out = (dir / "parts.h5").string();
  first.until = 7.5;
  REQUIRE(run_command(first) == 0);
  RunOptions rest = first;
  rest.until = 20.0;
  rest.overrides.clear();  // resume with the stored configuration
  REQUIRE(run_command(rest) == 0);

  check_same_trajectory(whole.out, rest.out);
  CHECK(TrajectoryFile(rest.out).series().Z_bottom == TrajectoryFile(whole.out).series().Z_bottom);
  fs::remove_all(dir);
}

namespace {

// File offset of one snapshot dataset's raw data (contiguous layout).
haddr_t dataset_offset(const std::string& path, const std::string& dataset) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t set = H5Dopen2(file, dataset.c_str(), H5P_DEFAULT);
  const haddr_t offset = H5Dget_offset(set);
  H5Dclose(set);
  H5Fclose(file);
  return offset;
}

void flip_byte(const std::string& path, haddr_t offset) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(static_cast<std::streamoff>(offset));
  char c;
  f.get(c);
  c = static_cast<char>(c ^ 0x10);
  f.seekp(static_cast<std::streamoff>(offset));
  f.put(c);
}

}  // namespace

TEST_CASE("a flipped byte in a snapshot is detected and resume falls back to the previous one", "[exactness]") {
  const fs::path dir = scratch_dir("flip");
  RunOptions run{"", small_scene_overrides(), 10.0, (dir / "t.h5").string(), 2.5, 10};
  REQUIRE(run_command(run) == 0);
  const std::string reference = (dir / "reference.h5").string();
  fs::copy_file(run.out, reference);

  TrajectoryFile file(run.out);
  const auto steps = file.snapshot_steps();
  REQUIRE(steps.size() == 5);
  const std::int64_t last = steps.back();
  flip_byte(run.out, dataset_offset(run.out, "snapshots/" + snapshot_name(last) + "/vx") + 13);
  CHECK_THROWS_AS(file.snapshot(last), DamagedSnapshot);
  CHECK_NOTHROW(file.snapshot(steps[steps.size() - 2]));

  // Resuming to the same end recomputes the damaged snapshot, bit for bit.
  std::string err;
  const int code = run_slipfork("run --until 10 --out " + run.out, &err);
  INFO(err);
  CHECK(code == 0);
  CHECK(err.find("damaged") != std::string::npos);
  CHECK(err.find("using the previous intact snapshot") != std::string::npos);
  const std::string report = divergence(TrajectoryFile(run.out).snapshot(last), TrajectoryFile(reference).snapshot(last));
  INFO(report);
  CHECK(report.empty());
  fs::remove_all(dir);
}

TEST_CASE("a truncated trajectory file is refused with a message and exit 2", "[exactness]") {
  const fs::path dir = scratch_dir("truncate");
  RunOptions run{"", small_scene_overrides(), 5.0, (dir / "t.h5").string(), 2.5, 10};
  REQUIRE(run_command(run) == 0);
  const auto size = fs::file_size(run.out);
  fs::resize_file(run.out, size / 2);
  CHECK_THROWS_AS(TrajectoryFile(run.out), InputError);
  std::string err;
  CHECK(run_slipfork("info " + run.out, &err) == 2);
  CHECK(err.find(run.out) != std::string::npos);
  CHECK(fs::file_size(run.out) == size / 2);  // refused, not touched
  fs::remove_all(dir);
}

TEST_CASE("kill -9 at any moment leaves a readable file whose resume equals the uninterrupted run", "[exactness]") {
  const fs::path dir = scratch_dir("kill");
  const std::string scene = "--set grains.n=200 --set box.lx=8 --set box.ly=5 --set drive.vd=0.1";
  const std::string whole = (dir / "whole.h5").string(), killed = (dir / "killed.h5").string();
  REQUIRE(run_slipfork("run " + scene + " --until 30 --snapshot-every 0.5 --out " + whole) == 0);
  // Kill the run again and again at staggered moments; after each kill the
  // file (once it exists) must open with an intact last snapshot.
  int kills = 0;
  for (int attempt = 0; attempt < 12; ++attempt) {
    const double delay = 0.05 + 0.037 * attempt;
    const std::string args = fs::exists(killed) ? "" : scene + " ";
    const std::string cmd = "timeout -s KILL " + std::to_string(delay) + " " + SLIPFORK_BINARY + " run " + args +
                            "--until 30 --snapshot-every 0.5 --out " + killed + " >/dev/null 2>&1";
    const int status = std::system(cmd.c_str());
    if (WIFEXITED(status) && WEXITSTATUS(status) == 137) ++kills;
    if (!fs::exists(killed)) continue;
    TrajectoryFile file(killed);
    const auto steps = file.snapshot_steps();
    REQUIRE_FALSE(steps.empty());
    CHECK_NOTHROW(file.snapshot(steps.back()));
  }
  CHECK(kills > 0);
  REQUIRE(run_slipfork("run --until 30 --out " + killed) == 0);
  TrajectoryFile a(whole), b(killed);
  const auto last = a.snapshot_steps().back();
  const std::string report = divergence(a.snapshot(last), b.snapshot(last));
  INFO(report);
  CHECK(report.empty());
  CHECK(a.series().X == b.series().X);
  fs::remove_all(dir);
}

TEST_CASE("selecting contacts among the near pairs gives the whole list's run bit for bit", "[exactness]") {
  // Over a slip, so contacts open and close and the near pairs are taken
  // from the list again many times between list builds. `whole` makes every
  // listed pair near (the plain selection over the list); `unread` is never
  // captured before the end, so the springs stay with its near pairs.
  const Config config = small_scene();
  Engine near = prepare(config);
  Engine whole = near, unread = near;
  whole.set_near_margin(std::numeric_limits<double>::infinity());
  const std::int64_t end = near.step_count() + 3000;
  bool slipped = false;
  while (near.step_count() < end) {
    near.run_steps(100);
    whole.run_steps(100);
    unread.run_steps(100);
    slipped |= near.plate().VX > config.slips.threshold;
    const std::string report = divergence(near.capture(), whole.capture());
    INFO("step " << near.step_count() << ":\n" << report);
    REQUIRE(report.empty());
  }
  INFO("near refreshes " << near.near_refreshes() << ", list builds " << near.neighbours().builds()
                         << ", near pairs " << near.near_pairs() << " of " << near.neighbours().pairs());
  CHECK(slipped);
  CHECK(near.near_refreshes() > 10 * near.neighbours().builds());
  CHECK(near.near_pairs() < near.neighbours().pairs());
  CHECK(whole.near_pairs() == whole.neighbours().pairs());
  CHECK(divergence(unread.capture(), whole.capture()).empty());
}

TEST_CASE("the phase timers change no bit of the run and read no clock unless turned on", "[exactness]") {
  const Config config = small_scene();
  Engine untimed = prepare(config);
  const PhaseTimes before = untimed.times();
  Engine timed = untimed;
  timed.time_phases(true);
  untimed.run_steps(500);
  timed.run_steps(500);
  const std::string report = divergence(untimed.capture(), timed.capture());
  INFO(report);
  CHECK(report.empty());
  // off by default: nothing added to the sums in 500 steps
  CHECK(untimed.times().integration == before.integration);
  CHECK(untimed.times().neighbours == before.neighbours);
  CHECK(untimed.times().contacts == before.contacts);
  // on: the contact phase alone takes most of a step, so its sum grows
  CHECK(timed.times().contacts > before.contacts);
  CHECK(timed.times().integration > before.integration);
}
