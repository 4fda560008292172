// A sweep job file (TOML): the trajectory, which slips, fork times relative
// to each, frequencies, kinds, shapes, amplitudes, and the output. Parsed
// once into this validated struct.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "engine/config.hpp"
#include "replica/perturbation.hpp"

namespace slipfork {

struct SweepJob {
  std::string origin;  // the job file, or "built-in demo"
  std::string text;    // as given; stored in the results file
  // [trajectory]
  std::string trajectory;
  double until = 0;
  std::optional<double> snapshot_every;
  std::optional<std::int64_t> series_every;
  // [scene]: the keys of `slipfork run`; absent = the trajectory file's own (or the defaults)
  std::optional<Config> scene;
  // [slips]
  double min_size = 0;
  std::int64_t count = 0;     // stop after this many selected slips (0: all up to `until`)
  std::vector<double> times;  // explicit slip start times (each within 0.5 of a slip's t_s)
  // [forks]: fork times t_s - offset
  std::vector<double> offsets;
  // [pulses]
  std::vector<double> omegas;
  std::vector<PulseKind> kinds;
  std::vector<PulseShape> shapes;
  std::vector<double> alphas;
  double tau = 10;
  // [reduce]
  double beta = 0.2;
  // [output]
  std::string results;
};

SweepJob load_job(const std::string& path);  // throws InputError naming the file and key
SweepJob parse_job(const std::string& text, const std::string& origin);
// The built-in demo: scene `paper`, the first large slip, 10 frequencies, P+, alpha = 0.02.
SweepJob demo_job();
// Keys whose change would invalidate stored results (the scene, the
// trajectory file, tau), with their differing values named.
std::vector<std::string> conflicting_keys(const SweepJob& stored, const SweepJob& given);

}  // namespace slipfork
