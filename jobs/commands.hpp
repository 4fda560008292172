// The slipfork subcommands. Each returns the process exit code: 0 done,
// 2 bad input (InputError), 3 the simulation became unphysical.
#pragma once
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

namespace slipfork {

constexpr int kExitBadInput = 2;
constexpr int kExitUnphysical = 3;

struct RunOptions {
  std::string config_path;
  std::vector<std::string> overrides;
  double until = 0;
  std::string out;
  std::optional<double> snapshot_every;  // time units
  std::optional<std::int64_t> series_every;  // steps
};
int run_command(const RunOptions& options);

int slips_command(const std::string& path, std::optional<double> threshold, std::ostream& out);
int info_command(const std::string& path, std::ostream& out);
// The time series as CSV: step,t,X,Z,V_x,X_a,sigma,W,kinetic_energy.
int series_command(const std::string& path, std::ostream& out);

struct ExportOptions {
  std::string path;
  double at = 0;
  std::string format;
  std::string out;
};
int export_command(const ExportOptions& options);

}  // namespace slipfork
