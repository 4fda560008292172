// results.h5: what a sweep has computed. Every row is one perturbed
// replica; written by copy and rename (rank 0 is the only writer), so a kill
// at any moment leaves the last complete version.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace slipfork {

constexpr const char* kResultsFormat = "slipfork-results";
constexpr int kResultsFormatVersion = 1;

struct SlipRecord {
  std::int64_t index = 0;  // position in the trajectory's slip catalogue
  double t_start = 0, t_end = 0, size = 0;
};

struct ReplicaResult {
  std::int64_t slip = 0, fork_step = 0;
  double t = 0;  // fork time
  std::int32_t kind = 0, shape = 0;
  double alpha = 0, omega = 0, tau = 0;
  std::int64_t k = 1;  // step divisor
  double dx_top = 0, dz_top = 0, response = 0;
};

struct FailedTask {
  std::int64_t slip = 0, fork_step = 0;
  std::string message;
};

struct ResultsContent {
  std::string job_text, job_origin;  // the latest version of the job
  double dt = 0;                     // the trajectory's time step
  std::vector<SlipRecord> slips;
  std::vector<ReplicaResult> results;
  std::vector<FailedTask> failed;
};

// Reads a results file; InputError naming the file when it is not one.
ResultsContent read_results(const std::string& path);
// Creates the file, or rewrites it with `slips` and `failed` replaced and
// `new_results` appended (atomically either way).
void write_results(const std::string& path, bool exists, const std::string& job_text, const std::string& job_origin,
                   double dt, const std::vector<SlipRecord>& slips, const std::vector<ReplicaResult>& new_results,
                   const std::vector<FailedTask>& failed);

}  // namespace slipfork
