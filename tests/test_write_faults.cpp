// Writes that fail, without root: every system call of a write of the
// trajectory and results files (storage/write_layer.hpp, HDF5's own writes
// of the temporary file included) made to fail in turn with ENOSPC and EIO.
// Each time: an IoError naming the file and the cause, the file still reads
// as its last complete version (its earlier files untouched byte for byte),
// no temporary file and no descriptor left, and a retry once the fault is
// lifted gives what an uninterrupted write gives.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "engine/prepare.hpp"
#include "jobs/driver.hpp"
#include "storage/hdf5_util.hpp"
#include "storage/results_file.hpp"
#include "storage/trajectory_file.hpp"
#include "storage/write_layer.hpp"
#include "scenes.hpp"
#include "trajectory_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;
using io::Call;

namespace {

constexpr int kErrors[] = {ENOSPC, EIO};

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every file under `dir`, by its name relative to `dir`, with its bytes.
std::map<std::string, std::string> files_in(const fs::path& dir) {
  std::map<std::string, std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = bytes_of(e.path());
  return out;
}

std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& [name, bytes] : files_in(dir)) out.push_back(name);
  return out;
}

std::vector<std::string> temporary_files(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& name : names_in(dir))
    if (name.size() >= 4 && name.compare(name.size() - 4, 4, ".tmp") == 0) out.push_back(name);
  return out;
}

int open_descriptors() {
  int n = 0;
  std::error_code ec;
  for (fs::directory_iterator it("/proc/self/fd", ec), end; !ec && it != end; it.increment(ec)) ++n;
  return n;
}

void restore(const fs::path& saved, const fs::path& dir) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::copy(saved, dir, fs::copy_options::recursive);
}

// One write to make fail: `write` performs it on the file `file` in a folder
// that `saved` held before it (copied); `reference` is the folder an
// uninterrupted write leaves. `reads_as_before(dir)` and `reads_as_after(dir)`
// check what the file in `dir` reads as. A retry repeats the write where the
// file still reads as before it (what a rerun of slipfork finds to do).
struct WriteUnderTest {
  std::string what;
  std::string file;
  fs::path saved, reference;
  std::function<void(const fs::path&)> write, reads_as_before, reads_as_after;
  // Rules in force for the whole write (a link refused, so the segment is a copy).
  std::vector<std::pair<Call, int>> setting{};
};

io::Fault& with_setting(io::Fault& fault, const WriteUnderTest& w) {
  for (const auto& [kind, error] : w.setting) fault.also(kind, 1, error);
  return fault;
}

// Injects each errno at each call the write makes, one write per call and
// errno; returns how many writes were made to fail.
int fail_every_call(const WriteUnderTest& w, const fs::path& work) {
  // the calls of the uninterrupted write, in order
  restore(w.saved, work);
  std::vector<io::CallRecord> calls;
  {
    io::Fault counting;
    with_setting(counting, w);
    w.write(work);
    calls = counting.log();
  }
  const std::string path = (work / w.file).string();
  // the commit: the last rename onto the file itself
  std::size_t commit = calls.size();
  for (std::size_t k = 0; k < calls.size(); ++k)
    if (calls[k].kind == Call::rename && calls[k].path == path) commit = k;
  REQUIRE(commit < calls.size());
  w.reads_as_after(work);
  REQUIRE(names_in(work) == names_in(w.reference));

  int failed_writes = 0;
  std::map<Call, int> seen;
  for (std::size_t position = 0; position < calls.size(); ++position) {
    const Call kind = calls[position].kind;
    const int nth = ++seen[kind];
    if (calls[position].failed) continue;  // one of the setting's
    for (const int error : kErrors) {
      INFO(w.what << ": call " << position + 1 << " of " << calls.size() << ", " << io::call_name(kind) << " #" << nth
                  << " (" << calls[position].path << ") fails with " << std::strerror(error));
      restore(w.saved, work);
      const auto before = files_in(work);
      const int descriptors = open_descriptors();
      std::string message;
      {
        io::Fault fault;
        with_setting(fault, w).also(kind, nth, error);
        try {
          w.write(work);
        } catch (const IoError& e) {
          message = e.what();
        }
        // the call made to fail is the one meant: the calls before it are those of the uninterrupted write
        const auto log = fault.log();
        REQUIRE(log.size() > position);
        CHECK(log[position].kind == kind);
        CHECK(log[position].path == calls[position].path);
        CHECK(log[position].failed);
      }
      INFO("IoError: " << message);
      REQUIRE_FALSE(message.empty());
      ++failed_writes;
      CHECK(message.find(path) != std::string::npos);
      CHECK(message.find(std::strerror(error)) != std::string::npos);
      CHECK(message.find("HDF5") == std::string::npos);
      CHECK(open_descriptors() == descriptors);
      CHECK(temporary_files(work).empty());
      if (position > commit) {
        // only the directory's fsync was left: the new version is there, and the message says it may not last
        CHECK(message.find("may not survive a power loss") != std::string::npos);
        w.reads_as_after(work);
      } else {
        w.reads_as_before(work);
        // no byte of what was there changed
        const auto now = files_in(work);
        for (const auto& [name, bytes] : before) {
          INFO("file " << name);
          CHECK((now.count(name) == 1 && now.at(name) == bytes));
        }
        // the fault lifted, the write again
        w.write(work);
        w.reads_as_after(work);
      }
      CHECK(names_in(work) == names_in(w.reference));
      CHECK(temporary_files(work).empty());
      // the segments are the earlier main files, byte for byte (a link or a copy)
      const auto completed = files_in(work);
      for (const auto& [name, bytes] : files_in(w.reference))
        if (name != w.file) {
          INFO("file " << name);
          CHECK((completed.count(name) == 1 && completed.at(name) == bytes));
        }
    }
  }
  return failed_writes;
}

// A fresh folder on a tmpfs where there is one (/dev/shm): the hundreds of
// writes' fsyncs then cost nothing. Elsewhere, scenes.hpp's scratch_dir.
fs::path fast_scratch_dir(const std::string& name) {
  std::error_code ec;
  const fs::path shm = "/dev/shm";
  if (!fs::is_directory(shm, ec) || ::access(shm.c_str(), W_OK | X_OK) != 0) return scratch_dir(name);
  const fs::path dir = shm / ("slipfork_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A folder of the writes' files for the whole test run, removed at its end.
struct Scratch {
  fs::path dir = fast_scratch_dir("write_faults");
  ~Scratch() {
    std::error_code ignored;
    fs::remove_all(dir, ignored);
  }
};
const fs::path& scratch() {
  static const Scratch s;
  return s.dir;
}

// ---- The trajectory: its creation, a first append (which makes t.h5.seg/) and a second one.

// What a trajectory file reads as: its snapshot steps, its series and its
// newest snapshot (the older ones are in segments whose bytes are compared).
struct TrajectoryContent {
  std::vector<std::int64_t> steps;
  Series series;
  DynamicState newest;
};

TrajectoryContent read_trajectory(const fs::path& file) {
  TrajectoryContent c;
  if (!fs::exists(file)) return c;
  const TrajectoryFile t(file.string());
  c.steps = t.snapshot_steps();
  c.series = t.series();
  if (!c.steps.empty()) c.newest = t.snapshot(c.steps.back());
  return c;
}

void check_reads_as(const fs::path& file, const TrajectoryContent& expected) {
  if (expected.steps.empty()) {
    CHECK_FALSE(fs::exists(file));
    return;
  }
  const TrajectoryContent c = read_trajectory(file);
  REQUIRE(c.steps == expected.steps);
  CHECK(c.series.step == expected.series.step);
  CHECK(c.series.X == expected.series.X);
  CHECK(c.series.V_x == expected.series.V_x);
  CHECK(c.series.kinetic_energy == expected.series.kinetic_energy);
  const std::string report = divergence(c.newest, expected.newest);
  INFO("snapshot at step " << c.steps.back() << ":\n" << report);
  CHECK(report.empty());
}

const std::vector<WriteUnderTest>& trajectory_writes() {
  static const std::vector<WriteUnderTest> writes = [] {
    const fs::path dir = scratch() / "trajectory";
    const Config config = small_scene();
    Engine engine = prepare(config);
    const TrajectoryHeader header{config, to_toml(config), kTrajectoryFormatVersion, code_version(), 10, 5};
    const SceneGeometry geometry = engine.geometry();
    // the rows and snapshot of each write, as the driver makes them
    std::vector<Series> rows(3);
    std::vector<DynamicState> snapshots;
    std::vector<std::int64_t> previous;
    rows[0].record(engine);
    snapshots.push_back(engine.capture());
    for (int w = 1; w < 3; ++w) {
      previous.push_back(engine.step_count());
      for (int s = 0; s < 10; ++s) {
        engine.step();
        if (engine.step_count() % 5 == 0) rows[static_cast<std::size_t>(w)].record(engine);
      }
      snapshots.push_back(engine.capture());
    }
    auto write = [=](std::size_t w) {
      return [=](const fs::path& at) {
        const std::string path = (at / "t.h5").string();
        if (w == 0)
          TrajectoryFile::create(path, header, geometry, rows[0], snapshots[0]);
        else
          TrajectoryFile::append(path, previous[w - 1], rows[w], snapshots[w]);
      };
    };
    // the folder before each write and after the last, and what its file reads as
    std::vector<fs::path> states;
    std::vector<TrajectoryContent> contents;
    for (std::size_t w = 0; w <= 3; ++w) {
      states.push_back(dir / ("state" + std::to_string(w)));
      fs::create_directories(states.back());
      if (w > 0) {
        fs::copy(states[w - 1], states.back(), fs::copy_options::recursive);
        write(w - 1)(states.back());
      }
      contents.push_back(read_trajectory(states.back() / "t.h5"));
    }
    REQUIRE(contents[3].steps == std::vector<std::int64_t>{0, 10, 20});
    std::vector<WriteUnderTest> out;
    const char* names[] = {"trajectory create", "trajectory first append", "trajectory append"};
    for (std::size_t w = 0; w < 3; ++w)
      out.push_back({names[w], "t.h5", states[w], states[w + 1], write(w),
                     [before = contents[w]](const fs::path& at) { check_reads_as(at / "t.h5", before); },
                     [after = contents[w + 1]](const fs::path& at) { check_reads_as(at / "t.h5", after); }});
    return out;
  }();
  return writes;
}

// ---- The results file: the first write, the second (which makes results.h5.seg/) and a third.

std::vector<ReplicaResult> task_rows(int task) {
  std::vector<ReplicaResult> out(3);
  for (std::size_t k = 0; k < out.size(); ++k) {
    ReplicaResult& r = out[k];
    r.slip = 1;
    r.fork_step = 100 * task + static_cast<std::int64_t>(k);
    r.t = 0.5 * static_cast<double>(r.fork_step);
    r.dx_top = 1e-3 * static_cast<double>(task + 1);
    r.dz_top = -2e-4 * static_cast<double>(k);
    r.response = r.norm = 0.25 + static_cast<double>(k);
    for (int z = 0; z < 4; ++z) r.layers.push_back({z, 1e-4 * z + static_cast<double>(task)});
    r.computed_by = "slipfork test on this host";
  }
  return out;
}

void check_same_results(const ResultsContent& a, const ResultsContent& b) {
  CHECK(a.job_text == b.job_text);
  CHECK(a.dt == b.dt);
  REQUIRE(a.results.size() == b.results.size());
  for (std::size_t k = 0; k < a.results.size(); ++k) {
    const ReplicaResult &x = a.results[k], &y = b.results[k];
    // every column of the row, as the results file's description lists them
    std::vector<double> cx, cy;
    for_each_column(x, [&cx](const char*, const auto& v) { cx.push_back(static_cast<double>(v)); });
    for_each_column(y, [&cy](const char*, const auto& v) { cy.push_back(static_cast<double>(v)); });
    CHECK(cx == cy);
    CHECK(x.norm == y.norm);
    REQUIRE(x.layers.size() == y.layers.size());
    for (std::size_t z = 0; z < x.layers.size(); ++z) CHECK(x.layers[z].dx == y.layers[z].dx);
    CHECK(x.computed_by == y.computed_by);
  }
  REQUIRE(a.slips.size() == b.slips.size());
  for (std::size_t k = 0; k < a.slips.size(); ++k) {
    CHECK(a.slips[k].t_start == b.slips[k].t_start);
    CHECK(a.slips[k].size == b.slips[k].size);
  }
  REQUIRE(a.failed.size() == b.failed.size());
  for (std::size_t k = 0; k < a.failed.size(); ++k) CHECK(a.failed[k].message == b.failed[k].message);
}

const std::vector<WriteUnderTest>& results_writes() {
  static const std::vector<WriteUnderTest> writes = [] {
    const fs::path dir = scratch() / "results";
    auto write = [](int w) {
      return [w](const fs::path& at) {
        std::vector<SlipRecord> slips{{0, 1, 10.0, 11.0, 0.1, NAN}};
        if (w == 2) slips.push_back({0, 2, 30.0, 31.5, 0.2, 25.0});
        std::vector<FailedTask> failed;
        if (w >= 1) failed.push_back({0, 1, 7, "a task failed\nwith this message"});
        write_results((at / "results.h5").string(), w > 0, "[job]\nwrite = " + std::to_string(w) + "\n", "job.toml",
                      {{"", 1, "traj.h5", 0.005}}, slips, task_rows(w), {}, failed);
      };
    };
    std::vector<fs::path> states;
    std::vector<std::optional<ResultsContent>> contents;
    for (int w = 0; w <= 3; ++w) {
      states.push_back(dir / ("state" + std::to_string(w)));
      fs::create_directories(states.back());
      if (w > 0) {
        fs::copy(states[static_cast<std::size_t>(w - 1)], states.back(), fs::copy_options::recursive);
        write(w - 1)(states.back());
        contents.push_back(read_results((states.back() / "results.h5").string()));
      } else {
        contents.push_back(std::nullopt);
      }
    }
    REQUIRE(contents[3]->results.size() == 9);
    auto reads_as = [](std::optional<ResultsContent> expected) {
      return [expected](const fs::path& at) {
        if (!expected)
          CHECK_FALSE(fs::exists(at / "results.h5"));
        else
          check_same_results(read_results((at / "results.h5").string()), *expected);
      };
    };
    std::vector<WriteUnderTest> out;
    const char* names[] = {"results first write", "results second write", "results third write"};
    for (std::size_t w = 0; w < 3; ++w)
      out.push_back({names[w], "results.h5", states[w], states[w + 1], write(static_cast<int>(w)), reads_as(contents[w]),
                     reads_as(contents[w + 1])});
    return out;
  }();
  return writes;
}

// The same write on a file system without hard links: the segment is a
// copy (copy_file_range, or read and write where the kernel cannot).
WriteUnderTest without_links(const WriteUnderTest& w, bool by_read_and_write) {
  WriteUnderTest copy = w;
  copy.what += by_read_and_write ? ", segment copied by read and write" : ", segment copied";
  copy.setting = {{Call::link, EXDEV}};
  if (by_read_and_write) copy.setting.push_back({Call::copy, EOPNOTSUPP});
  return copy;
}

}  // namespace

TEST_CASE("every call of a trajectory write failing with ENOSPC or EIO leaves the last version and a retry completes it", "[io]") {
  int failed = 0;
  for (const auto& w : trajectory_writes()) failed += fail_every_call(w, scratch() / "work");
  CHECK(failed >= 2 * (7 + 12 + 12));
}

TEST_CASE("every call of a results write failing with ENOSPC or EIO leaves the last rows and a retry completes it", "[io]") {
  int failed = 0;
  for (const auto& w : results_writes()) failed += fail_every_call(w, scratch() / "work");
  CHECK(failed >= 2 * (7 + 12 + 12));
}

TEST_CASE("every call of an append whose segment is a copy failing with ENOSPC or EIO leaves the last version", "[io]") {
  // the appends to a folder of segments (the first write of either file keeps none)
  for (const bool by_read_and_write : {false, true}) {
    CHECK(fail_every_call(without_links(trajectory_writes()[2], by_read_and_write), scratch() / "work") > 0);
    CHECK(fail_every_call(without_links(results_writes()[2], by_read_and_write), scratch() / "work") > 0);
  }
}

TEST_CASE("every call of a rewrite of a file from itself failing with ENOSPC or EIO leaves the file as it was", "[io]") {
  // as a resume from inside a version-1 file rewrites it: HDF5 opens the file itself, read through the layer
  const WriteUnderTest& append = trajectory_writes()[2];
  auto marked = [](const fs::path& at) {
    h5::QuietErrors quiet;
    h5::Handle f(H5Fopen((at / "t.h5").string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "open");
    return H5Aexists(f, "mark") > 0;
  };
  WriteUnderTest rewrite{"trajectory rewritten from itself", "t.h5", append.saved, append.saved,
                         [](const fs::path& at) {
                           h5::write_atomically((at / "t.h5").string(), true,
                                                [](hid_t f) { h5::write_attribute<std::int64_t>(f, "mark", 1); });
                         },
                         [&](const fs::path& at) {
                           CHECK_FALSE(marked(at));
                           append.reads_as_before(at);
                         },
                         [&](const fs::path& at) {
                           CHECK(marked(at));
                           append.reads_as_before(at);
                         }};
  CHECK(fail_every_call(rewrite, scratch() / "work") >= 2 * 7);
}

TEST_CASE("the fault layer sees every call of a write: the file's bytes HDF5 wrote and the copy of a segment", "[io]") {
  const WriteUnderTest& append = trajectory_writes()[2];
  const fs::path work = scratch() / "work";
  const std::string path = (work / append.file).string();
  auto count = [](const std::vector<io::CallRecord>& log, Call kind, const std::string& file) {
    return std::count_if(log.begin(), log.end(), [&](const io::CallRecord& c) { return c.kind == kind && c.path == file; });
  };
  {
    restore(append.saved, work);
    io::Fault counting;
    append.write(work);
    const auto log = counting.log();
    CHECK(counting.injected() == 0);
    CHECK(count(log, Call::write, path + ".tmp") == 1);  // the file HDF5 made, written out whole
    CHECK(count(log, Call::fsync, path + ".tmp") == 1);
    CHECK(count(log, Call::close, path + ".tmp") == 1);
    CHECK(count(log, Call::rename, path) == 1);
    CHECK(count(log, Call::link, path + ".seg/" + snapshot_name(10) + ".h5.tmp") == 1);
    CHECK(counting.calls(Call::fsync_dir) == 2);  // the folder of segments, then the file's
    CHECK(counting.calls(Call::copy) == 0);
  }
  {
    restore(append.saved, work);
    io::Fault no_links(Call::link, 1, EXDEV);
    append.write(work);
    const std::string segment = path + ".seg/" + snapshot_name(10) + ".h5";
    const auto log = no_links.log();
    CHECK(no_links.injected() == 1);
    CHECK(count(log, Call::copy, segment + ".tmp") >= 1);
    CHECK(count(log, Call::fsync, segment + ".tmp") == 1);
    CHECK(count(log, Call::rename, segment) == 1);
    // the copy is the file as it was, byte for byte
    CHECK(bytes_of(segment) == bytes_of(append.saved / append.file));
  }
}

TEST_CASE("a driven run whose snapshot write fails goes on after a retry or a resume to the same trajectory", "[io]") {
  const fs::path dir = fast_scratch_dir("faults_driver");
  DriverOptions options;
  options.config = small_scene();
  options.snapshot_every = 0.05;  // 10 steps
  options.series_every = 5;
  auto at = [&options, &dir](const char* name) {
    fs::create_directories(dir / name);
    options.path = (dir / name / "t.h5").string();
    return options;
  };
  { TrajectoryDriver prepared(at("prepared")); }
  const std::int64_t target = 40;
  restore(dir / "prepared", dir / "ref");
  {
    TrajectoryDriver ref(at("ref"));
    while (ref.engine().step_count() < target) ref.advance(target);
  }
  for (const bool resume : {false, true})
    for (const int error : kErrors) {
      INFO((resume ? "resumed" : "retried") << " after " << std::strerror(error));
      restore(dir / "prepared", dir / "run");
      const DriverOptions run_options = at("run");
      std::string message;
      {
        TrajectoryDriver run(run_options);
        {
          // the file's fsync of the third snapshot (one per append: steps 10, 20, 30)
          io::Fault fault(Call::fsync, 3, error);
          try {
            while (run.engine().step_count() < target) run.advance(target);
          } catch (const IoError& e) {
            message = e.what();
          }
          CHECK(fault.injected() == 1);
        }
        INFO(message);
        CHECK(message.find(run_options.path) != std::string::npos);
        CHECK(message.find(std::strerror(error)) != std::string::npos);
        CHECK(TrajectoryFile(run_options.path).snapshot_steps() == std::vector<std::int64_t>{0, 10, 20});
        CHECK(temporary_files(dir / "run").empty());
        if (!resume) {
          run.snapshot_now();  // the same write again
          while (run.engine().step_count() < target) run.advance(target);
        }
      }
      if (resume) {
        TrajectoryDriver resumed(run_options);
        CHECK(resumed.engine().step_count() == 20);
        while (resumed.engine().step_count() < target) resumed.advance(target);
      }
      check_same_trajectory(run_options.path, (dir / "ref" / "t.h5").string());
      CHECK(names_in(dir / "run") == names_in(dir / "ref"));
    }
  fs::remove_all(dir);
}
