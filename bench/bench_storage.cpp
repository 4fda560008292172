// Storage benchmark: the cost of one trajectory write (series rows and a
// snapshot, TrajectoryFile::append, fsyncs included) as the trajectory grows.
// Prepares the 200-grain scene of `slipfork run --set grains.n=200 --set
// box.lx=10`, then appends a snapshot every `--steps` steps (with a series row
// every 20 steps, as the driver does) and prints the mean and median time of
// the writes around the 10th and around the Nth snapshot, and their ratio.
//
//   build/bench_storage [--snapshots 2000] [--steps 50] [--dir DIR]
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "engine/prepare.hpp"
#include "engine/trajectory_file.hpp"

using namespace slipfork;
namespace fs = std::filesystem;

namespace {

struct Window {
  double mean_ms = 0, median_ms = 0;
};

// The writes numbered [at - 10, at + 10) (1-based), clipped to what exists.
Window window(const std::vector<double>& ms, std::size_t at) {
  const std::size_t lo = at > 10 ? at - 10 : 0, hi = std::min(ms.size(), at + 10);
  std::vector<double> w(ms.begin() + static_cast<std::ptrdiff_t>(lo), ms.begin() + static_cast<std::ptrdiff_t>(hi));
  Window out;
  for (const double x : w) out.mean_ms += x / static_cast<double>(w.size());
  std::sort(w.begin(), w.end());
  out.median_ms = w[w.size() / 2];
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_storage: per-write time of the trajectory file at the 10th and at the Nth snapshot"};
  std::size_t snapshots = 2000;
  std::int64_t steps = 50;
  std::string dir = (fs::temp_directory_path() / "slipfork_bench_storage").string();
  app.add_option("--snapshots", snapshots, "snapshots to append (the second window is centred on this one)");
  app.add_option("--steps", steps, "steps between snapshots");
  app.add_option("--dir", dir, "scratch directory (emptied)");
  CLI11_PARSE(app, argc, argv);

  const Config config = load_config("", {"grains.n=200", "box.lx=10"});
  std::fprintf(stderr, "preparing 200 grains...\n");
  Engine engine = prepare(config);
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = dir + "/traj.h5";
  const TrajectoryHeader header{config, to_toml(config), kTrajectoryFormatVersion, code_version(), steps, 20};
  Series rows;
  rows.record(engine);
  TrajectoryFile::create(path, header, engine.geometry(), rows, engine.capture());
  rows.clear();

  std::vector<double> ms;
  std::int64_t last = engine.step_count();
  for (std::size_t k = 0; k < snapshots + 10; ++k) {
    for (std::int64_t s = 0; s < steps; ++s) {
      engine.step();
      if (engine.step_count() % 20 == 0) rows.record(engine);
    }
    const auto start = std::chrono::steady_clock::now();
    TrajectoryFile::append(path, last, rows, engine.capture());
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
    rows.clear();
    last = engine.step_count();
    if ((k + 1) % 500 == 0) std::fprintf(stderr, "  %zu snapshots\n", k + 1);
  }
  const Window a = window(ms, 10), b = window(ms, snapshots);
  std::uintmax_t bytes = fs::file_size(path);
  for (const auto& e : fs::directory_iterator(path + ".seg")) bytes += e.file_size();
  std::printf("per-write time, 200 grains, a snapshot every %lld steps, trajectory of %zu snapshots (%.1f MB)\n",
              static_cast<long long>(steps), ms.size() + 1, static_cast<double>(bytes) / 1e6);
  std::printf("snapshot 10 (writes 1..20):     mean %.3f ms, median %.3f ms\n", a.mean_ms, a.median_ms);
  std::printf("snapshot %zu (writes %zu..%zu): mean %.3f ms, median %.3f ms\n", snapshots, snapshots - 9, snapshots + 10,
              b.mean_ms, b.median_ms);
  std::printf("ratio (mean) %.3f, ratio (median) %.3f\n", b.mean_ms / a.mean_ms, b.median_ms / a.median_ms);
  // the file reads back whole
  const TrajectoryFile file(path);
  const auto stored = file.snapshot_steps();
  if (stored.size() != ms.size() + 1 || file.series().size() == 0) {
    std::fprintf(stderr, "bench_storage: the file holds %zu snapshots, expected %zu\n", stored.size(), ms.size() + 1);
    return 1;
  }
  file.snapshot(stored.back());
  fs::remove_all(dir);
  return 0;
}
