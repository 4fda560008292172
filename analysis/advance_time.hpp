// Advance time of a slip: how long before the slip the replica response
// Delta x(t, W-1) rises above beta * delta_x(t_s) for good (SPEC, Replicas).
#pragma once
#include <optional>
#include <string>
#include <vector>

namespace slipfork {

struct AdvanceTime {
  std::optional<double> dt_a;  // empty when the window does not bracket the crossing
  std::string note;            // why it is empty (one short phrase, no commas), empty otherwise
};

// Advance time of a slip at t_s (SPEC): Delta t_a such that Delta x(t_s - Delta t_a) = threshold
// (= beta * delta_x(t_s)), the earliest fork time before t_s from which the response stays above the
// threshold up to t_s, with linear interpolation between fork times. fork_times ascending, all <= t_s,
// responses[i] = Delta x(fork_times[i], W-1). Pure function.
//
// "Stays above up to t_s" is judged on the sampled fork times only. Let j be the
// LAST index with responses[j] not above the threshold (a NaN response counts as
// not above). Then
//   - no such j (every sample above): the crossing lies before the window;
//     dt_a empty, note "above threshold over the whole window";
//   - j is the last sample: no advance (0 is never reported); dt_a empty,
//     note "not above threshold at the latest fork";
//   - otherwise t_c is where the line through (t_j, r_j) and (t_{j+1}, r_{j+1})
//     equals the threshold (t_c = t_j when r_j equals it), and dt_a = t_s - t_c.
//     If r_j or r_{j+1} is not finite (NaN or infinite) t_c cannot be placed:
//     dt_a empty, note "response at the crossing is not finite".
// Empty input: dt_a empty, note "no fork times". fork_times and responses of
// different sizes: throws std::invalid_argument. The ordering preconditions
// (ascending, <= t_s) are not checked.
AdvanceTime advance_time(const std::vector<double>& fork_times, const std::vector<double>& responses,
                         double t_s, double threshold);

}  // namespace slipfork
