// Advance time of a slip: how long before the slip the replica response
// Delta x(t, W-1) reaches beta * delta_x(t_s) (SPEC, Replicas), in one of two readings.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace slipfork {

// The two readings of SPEC's Delta x(t_s - Delta t_a, W-1) = beta delta_x(t_s):
// First: the earliest fork time at which the response reaches the threshold (the paper's
// literal definition); Stay: the earliest fork time from which it stays above it up to t_s.
enum class AdvanceRule { First, Stay };

std::string rule_name(AdvanceRule rule);

struct AdvanceTime {
  std::optional<double> dt_a;  // empty when the window does not bracket the crossing
  std::string note;            // why it is empty (one short phrase, no commas), empty otherwise
  // Set when the crossing lies before the window: the advance time is at least
  // t_s - (first fork time). dt_a is then empty.
  std::optional<double> lower_bound;
  // Set with dt_a: the crossing was interpolated between fork_times[*interval]
  // and fork_times[*interval + 1], the interval where this rule's answer is decided.
  std::optional<std::size_t> interval;
};

// Advance time of a slip at t_s (SPEC): Delta t_a such that Delta x(t_s - Delta t_a) = threshold
// (= beta * delta_x(t_s)), with linear interpolation between fork times. fork_times ascending,
// all <= t_s, responses[i] = Delta x(fork_times[i], W-1). Pure function.
//
// Rule Stay: the earliest fork time before t_s from which the response stays
// above the threshold up to t_s. "Stays above up to t_s" is judged on the
// sampled fork times only. Let j be the LAST index with responses[j] not above
// the threshold (a NaN response counts as not above). Then
//   - no such j (every sample above): the crossing lies before the window;
//     dt_a empty, lower_bound = t_s - t_0, note "above threshold over the whole window";
//   - j is the last sample: no advance (0 is never reported); dt_a empty,
//     note "not above threshold at the latest fork";
//   - otherwise t_c is where the line through (t_j, r_j) and (t_{j+1}, r_{j+1})
//     equals the threshold (t_c = t_j when r_j equals it), and dt_a = t_s - t_c.
//     If r_j or r_{j+1} is not finite (NaN or infinite) t_c cannot be placed:
//     dt_a empty, note "response at the crossing is not finite".
//
// Rule First: the earliest fork time at which the response reaches (>=) the
// threshold, whatever it does afterwards. Let i be the FIRST index with
// r_i >= threshold (a NaN never reaches). Then
//   - no such i: dt_a empty, note "not above threshold in the window";
//   - i == 0: the crossing lies before the window; dt_a empty,
//     lower_bound = t_s - t_0, note "reached at the first fork";
//   - otherwise t_c is where the line through (t_{i-1}, r_{i-1}) and (t_i, r_i)
//     equals the threshold (t_c = t_i exactly when r_i equals it), dt_a = t_s - t_c.
//     If r_{i-1} or r_i is not finite: dt_a empty, note "response at the crossing is not finite".
//
// Either rule: empty input gives dt_a empty, note "no fork times"; fork_times
// and responses of different sizes throw std::invalid_argument. The ordering
// preconditions (ascending, <= t_s) are not checked.
AdvanceTime advance_time(const std::vector<double>& fork_times, const std::vector<double>& responses,
                         double t_s, double threshold, AdvanceRule rule = AdvanceRule::Stay);

// One step of the bisection of forks.refine (docs/jobs.md): given the fork
// steps of one response curve (ascending, all at or before t_s), their
// responses and the threshold, the fork step to add next, or none. None when
// the rule gives no dt_a (no crossing, a lower bound, a non-finite response)
// or when the interval it is interpolated in is already narrower than `tol`
// (time units) or one step wide; otherwise the middle of that interval,
// rounded down to a whole step. A pure function of the samples: a sweep that
// adds this step, stores its response and asks again converges on the
// crossing, and resumed from any stored prefix asks for the same steps.
std::optional<std::int64_t> refinement_step(const std::vector<std::int64_t>& fork_steps, const std::vector<double>& responses,
                                            double dt, double t_s, double threshold, AdvanceRule rule, double tol);

}  // namespace slipfork
