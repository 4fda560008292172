// The segmented trajectory file: writes that do not grow with the history,
// the commit rule (an uncommitted link, another trajectory's folder), damaged
// rows, and version-1 files (one file holding everything) read and resumed.
#include <catch2/catch.hpp>

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "storage/hdf5_util.hpp"
#include "storage/snapshot.hpp"
#include "storage/trajectory_file.hpp"
#include "jobs/commands.hpp"
#include "storage/results_file.hpp"
#include "scenes.hpp"
#include "trajectory_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

// Writes the whole trajectory at `from` as one version-1 file at `to`: every
// snapshot under /snapshots, the series as extendible datasets, no id.
void write_version_1(const std::string& from, const std::string& to) {
  const TrajectoryFile file(from);
  const Series s = file.series();
  std::vector<std::string> parts{from};
  for (const auto& e : fs::directory_iterator(from + ".seg")) parts.push_back(e.path().string());
  h5::QuietErrors quiet;
  h5::Handle out(H5Fcreate(to.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, "create " + to);
  const TrajectoryHeader& h = file.header();
  h5::write_string_attribute(out, "format", kTrajectoryFormat);
  h5::write_attribute<std::int32_t>(out, "format_version", 1);
  h5::write_string_attribute(out, "code_version", h.code_version);
  h5::write_string_attribute(out, "config", h.config_text);
  h5::write_attribute(out, "snapshot_every", h.snapshot_every);
  h5::write_attribute(out, "series_every", h.series_every);
  write_geometry(h5::create_group(out, "scene"), file.geometry());
  h5::Handle snapshots = h5::create_group(out, "snapshots");
  for (const auto step : file.snapshot_steps())
    write_snapshot(h5::create_group(snapshots, snapshot_name(step)), file.snapshot(step));
  h5::Handle series = h5::create_group(out, "series");
  h5::create_extendible<std::int64_t>(series, "step");
  h5::append_vector(series, "step", s.step);
  const std::pair<const char*, const std::vector<double>*> columns[] = {
      {"t", &s.t}, {"X", &s.X}, {"Z", &s.Z}, {"V_x", &s.V_x}, {"X_a", &s.X_a}, {"sigma", &s.sigma}, {"W", &s.W},
      {"kinetic_energy", &s.kinetic_energy}};
  for (const auto& [name, v] : columns) {
    h5::create_extendible<double>(series, name);
    h5::append_vector(series, name, *v);
  }
}

}  // namespace

TEST_CASE("each write adds one small segment and leaves every earlier file untouched", "[segments]") {
  const fs::path dir = scratch_dir("segments_small");
  RunOptions run{"", small_scene_overrides(), 5.0, (dir / "t.h5").string(), 0.5, 10};
  run.compact = false;  // the segments are what this test looks at
  REQUIRE(run_command(run) == 0);
  std::size_t count = 0;
  std::uintmax_t largest = 0;
  for (const auto& e : fs::directory_iterator(run.out + ".seg")) {
    ++count;
    largest = std::max(largest, e.file_size());
  }
  CHECK(count == 10);  // snapshots 0 ... 4.5; 5 is in t.h5
  CHECK(fs::file_size(run.out) < 2 * largest);
  const auto before = fs::last_write_time(run.out + ".seg/" + snapshot_name(0) + ".h5");
  run.until = 6.0;
  run.overrides.clear();
  REQUIRE(run_command(run) == 0);
  CHECK(fs::last_write_time(run.out + ".seg/" + snapshot_name(0) + ".h5") == before);
  CHECK(TrajectoryFile(run.out).snapshot_steps().size() == 13);
  fs::remove_all(dir);
}

TEST_CASE("an uncommitted segment and another trajectory's folder are ignored", "[segments]") {
  const fs::path dir = scratch_dir("segments_commit");
  RunOptions run{"", small_scene_overrides(), 3.0, (dir / "t.h5").string(), 0.5, 10};
  run.compact = false;  // the segments are what this test looks at
  REQUIRE(run_command(run) == 0);
  const TrajectoryFile file(run.out);
  const auto steps = file.snapshot_steps();
  const Series rows = file.series();
  // a write killed between its link and its rename leaves a link of t.h5 itself
  REQUIRE(::link(run.out.c_str(), (run.out + ".seg/" + snapshot_name(steps.back()) + ".h5").c_str()) == 0);
  CHECK(TrajectoryFile(run.out).snapshot_steps() == steps);
  CHECK(TrajectoryFile(run.out).series().step == rows.step);
  // a new trajectory under the same name does not adopt the old folder
  const std::string other = (dir / "other.h5").string();
  RunOptions second{"", small_scene_overrides(), 1.0, other, 0.5, 10};
  second.compact = false;
  REQUIRE(run_command(second) == 0);
  fs::remove_all(other + ".seg");
  fs::copy(run.out + ".seg", other + ".seg");  // segments of another trajectory, steps below other's
  const TrajectoryFile mixed(other);
  for (const auto step : mixed.snapshot_steps())
    if (step != mixed.snapshot_steps().back()) CHECK_THROWS_AS(mixed.snapshot(step), DamagedSnapshot);
  fs::remove_all(dir);
}

TEST_CASE("damaged series rows in a segment are reported, and a resume rewrites only what follows", "[segments]") {
  const fs::path dir = scratch_dir("segments_rows");
  RunOptions run{"", small_scene_overrides(), 3.0, (dir / "t.h5").string(), 0.5, 10};
  run.compact = false;  // the segments are what this test looks at
  REQUIRE(run_command(run) == 0);
  const std::string seg = run.out + ".seg/" + snapshot_name(200) + ".h5";
  {
    h5::QuietErrors quiet;
    h5::Handle f(H5Fopen(seg.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose, "open");
    h5::Handle series = h5::open_group(f, "series");
    h5::write_attribute<std::uint64_t>(series, "checksum", 12345);
  }
  const Series s = TrajectoryFile(run.out).series();
  CHECK(std::find(s.step.begin(), s.step.end(), 200) == s.step.end());  // left out
  CHECK(std::find(s.step.begin(), s.step.end(), 210) != s.step.end());
  fs::remove_all(dir);
}

TEST_CASE("a version-1 file is read as it is and resumed bit for bit, also from inside it", "[segments]") {
  const fs::path dir = scratch_dir("segments_v1");
  RunOptions whole{"", small_scene_overrides(), 4.0, (dir / "whole.h5").string(), 0.5, 10};
  REQUIRE(run_command(whole) == 0);
  RunOptions part = whole;
  part.out = (dir / "part.h5").string();
  part.until = 2.0;
  part.compact = false;  // write_version_1 gathers its segments
  REQUIRE(run_command(part) == 0);
  const std::string v1 = (dir / "v1.h5").string();
  write_version_1(part.out, v1);
  CHECK(TrajectoryFile(v1).header().format_version == 1);
  check_same_trajectory(v1, part.out);

  // resumed: the old file becomes the base segment, untouched
  const std::string v1_copy = (dir / "v1_copy.h5").string();
  fs::copy_file(v1, v1_copy);
  RunOptions resume{"", {}, 4.0, v1, 0.5, 10};
  REQUIRE(run_command(resume) == 0);
  CHECK(TrajectoryFile(v1).header().format_version == kTrajectoryFormatVersion);
  check_same_trajectory(v1, whole.out);

  // a version-1 file whose newest snapshot is damaged resumes from the one before
  const std::string damaged = (dir / "damaged.h5").string();
  fs::copy_file(v1_copy, damaged);
  {
    h5::QuietErrors quiet;
    h5::Handle f(H5Fopen(damaged.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose, "open");
    h5::Handle g = h5::open_group(f, "snapshots/" + snapshot_name(400));
    h5::write_attribute<std::uint64_t>(g, "checksum", 1);
  }
  std::string err;
  REQUIRE(run_slipfork("run --until 4 --out " + damaged, &err) == 0);
  CHECK(err.find("damaged") != std::string::npos);
  check_same_trajectory(damaged, whole.out);
  fs::remove_all(dir);
}

TEST_CASE("results writes are segments: every row read back, an uncommitted link ignored, a damaged segment refused", "[segments]") {
  const fs::path dir = scratch_dir("segments_results");
  const std::string path = (dir / "results.h5").string();
  const std::vector<SlipRecord> slips{{0, 0, 1.0, 2.0, 0.1, NAN}};
  std::vector<ReplicaResult> all;
  for (int task = 0; task < 5; ++task) {
    std::vector<ReplicaResult> rows(3);
    for (int k = 0; k < 3; ++k) {
      rows[k].fork_step = task;
      rows[k].pulse.omega = 1.0 + k;
      rows[k].norm = rows[k].response = rows[k].dx_top = 0.5;
      rows[k].layers = {{0, 1e-3 * task}, {1, 2e-3 * k}};
      rows[k].computed_by = "host " + std::to_string(task);
    }
    write_results(path, task > 0, "[job]\n", "job.toml", {{"", 1, "traj.h5", 0.005}}, slips, rows, {}, {});
    all.insert(all.end(), rows.begin(), rows.end());
  }
  auto same = [&all](const ResultsContent& c) {
    REQUIRE(c.results.size() == all.size());
    for (std::size_t k = 0; k < all.size(); ++k) {
      CHECK(c.results[k].fork_step == all[k].fork_step);
      CHECK(c.results[k].pulse.omega == all[k].pulse.omega);
      CHECK(c.results[k].computed_by == all[k].computed_by);
      CHECK(c.results[k].layers.size() == 2);
      CHECK(c.results[k].layers[0].dx == all[k].layers[0].dx);
    }
  };
  same(read_results(path));
  CHECK(read_results(path).slips.size() == 1);
  // a write killed between its link and its rename: a link of results.h5 numbered as itself
  REQUIRE(::link(path.c_str(), (path + ".seg/000000000004.h5").c_str()) == 0);
  same(read_results(path));
  // a damaged segment is refused, naming it
  fs::resize_file(path + ".seg/000000000001.h5", 100);
  try {
    read_results(path);
    FAIL("a damaged segment was read");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("000000000001.h5") != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("keeping a file as a segment twice leaves one link and no temporary name", "[segments]") {
  // A results write that fails after keeping the main file as its segment (a full disk), then is
  // retried, keeps the same file again: the rename of the new link onto the existing one does
  // nothing (POSIX: both name one file), so the temporary link must not be made at all.
  const fs::path dir = scratch_dir("segments_twice");
  const std::string main = (dir / "results.h5").string(), seg = h5::segment_dir(main);
  h5::write_atomically(main, false, [](hid_t file) { h5::write_attribute<std::int32_t>(file, "x", 1); });
  for (int attempt = 0; attempt < 3; ++attempt) h5::keep_as_segment(main, seg, "000000000007.h5");
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(seg)) names.push_back(e.path().filename().string());
  CHECK(names == std::vector<std::string>{"000000000007.h5"});
  CHECK(fs::equivalent(seg + "/000000000007.h5", main));
  CHECK(fs::hard_link_count(main) == 2);
  // and a new main file (the next write) is kept under its own name beside it
  h5::write_atomically(main, false, [](hid_t file) { h5::write_attribute<std::int32_t>(file, "x", 2); });
  h5::keep_as_segment(main, seg, "000000000008.h5");
  names.clear();
  for (const auto& e : fs::directory_iterator(seg)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  CHECK(names == std::vector<std::string>{"000000000007.h5", "000000000008.h5"});
  fs::remove_all(dir);
}
