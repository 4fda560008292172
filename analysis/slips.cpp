#include "analysis/slips.hpp"

namespace slipfork {

std::vector<Slip> detect_slips(const std::vector<double>& t, const std::vector<double>& vx,
                               const std::vector<double>& x, double threshold) {
  std::vector<Slip> slips;
  bool slipping = false;
  std::size_t start = 0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    if (!slipping && vx[k] > threshold) {
      slipping = true;
      start = k;
    } else if (slipping && vx[k] <= threshold) {
      slipping = false;
      slips.push_back({t[start], t[k], x[k] - x[start]});
    }
  }
  return slips;
}

}  // namespace slipfork
