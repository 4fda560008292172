#include "analysis/slips.hpp"

namespace slipfork {

std::optional<Slip> SlipDetector::feed(double t, double vx, double x) {
  if (!slipping_ && vx > threshold_) {
    slipping_ = true;
    t_start_ = t;
    x_start_ = x;
  } else if (slipping_ && vx <= threshold_) {
    slipping_ = false;
    return Slip{t_start_, t, x - x_start_};
  }
  return std::nullopt;
}

std::vector<Slip> detect_slips(const std::vector<double>& t, const std::vector<double>& vx,
                               const std::vector<double>& x, double threshold) {
  SlipDetector detector(threshold);
  std::vector<Slip> slips;
  for (std::size_t k = 0; k < t.size(); ++k)
    if (auto slip = detector.feed(t[k], vx[k], x[k])) slips.push_back(*slip);
  return slips;
}

}  // namespace slipfork
