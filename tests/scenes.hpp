// Small scenes shared by the tests: a few hundred grains, fast to prepare.
#pragma once
#include <cstdio>
#include <cstdlib>
#include <sys/wait.h>
#include <unistd.h>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/config.hpp"

namespace slipfork::testing {

// 200 grains in an 8 x 5 box; loaded ten times faster than the paper scene
// so that slips come within a few thousand steps.
inline std::vector<std::string> small_scene_overrides() {
  return {"grains.n=200", "box.lx=8", "box.ly=5", "drive.vd=0.1"};
}
inline Config small_scene() { return load_config("", small_scene_overrides()); }

// A fresh, empty directory for one test's files.
inline std::filesystem::path scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("slipfork_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Runs the slipfork binary with arguments; returns its exit code, and its
// stderr in `err`.
inline int run_slipfork(const std::string& args, std::string* err = nullptr, std::string* out = nullptr) {
  static int counter = 0;
  const auto dir = std::filesystem::temp_directory_path();
  const std::string base = (dir / ("slipfork_cli_" + std::to_string(::getpid()) + "_" + std::to_string(counter++))).string();
  const std::string cmd = std::string(SLIPFORK_BINARY) + " " + args + " >" + base + ".out 2>" + base + ".err";
  const int status = std::system(cmd.c_str());
  auto slurp = [](const std::string& path) {
    std::string text;
    if (FILE* f = std::fopen(path.c_str(), "rb")) {
      char buf[4096];
      size_t n;
      while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
      std::fclose(f);
    }
    std::remove(path.c_str());
    return text;
  };
  const std::string e = slurp(base + ".err"), o = slurp(base + ".out");
  if (err) *err = e;
  if (out) *out = o;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace slipfork::testing
