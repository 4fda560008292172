#include "analysis/advance_time.hpp"

#include <cmath>
#include <stdexcept>

namespace slipfork {

AdvanceTime advance_time(const std::vector<double>& fork_times, const std::vector<double>& responses,
                         double t_s, double threshold) {
  if (fork_times.size() != responses.size())
    throw std::invalid_argument("advance_time: " + std::to_string(fork_times.size()) +
                                " fork times but " + std::to_string(responses.size()) + " responses");
  const std::size_t n = fork_times.size();
  if (n == 0) return {std::nullopt, "no fork times"};

  // Last sample not above the threshold; !(r > threshold) makes NaN "not above".
  std::size_t k = n;
  while (k > 0 && responses[k - 1] > threshold) --k;
  if (k == 0) return {std::nullopt, "above threshold over the whole window"};
  const std::size_t j = k - 1;
  if (j == n - 1) return {std::nullopt, "not above threshold at the latest fork"};

  const double t0 = fork_times[j], t1 = fork_times[j + 1];
  const double r0 = responses[j], r1 = responses[j + 1];
  if (!std::isfinite(r0) || !std::isfinite(r1))
    return {std::nullopt, "response at the crossing is not finite"};
  // r0 <= threshold < r1, so r1 - r0 > 0 and the fraction lies in [0, 1).
  const double frac = (threshold - r0) / (r1 - r0);
  const double t_c = t0 + frac * (t1 - t0);
  return {t_s - t_c, ""};
}

}  // namespace slipfork
