// Slips of the top plate, detected from its velocity series.
#pragma once
#include <optional>
#include <vector>

namespace slipfork {

struct Slip {
  double t_start, t_end, size;  // size: plate displacement X(t_end) - X(t_start)
};

// A slip starts at the first sample with V_x above the threshold and ends at
// the first later sample with V_x at or below it. A slip still under way at
// the last sample is not reported (its size is unknown).
// The same rule fed one sample at a time (the master detects slips live).
class SlipDetector {
 public:
  explicit SlipDetector(double threshold) : threshold_(threshold) {}
  // Returns the slip that this sample ends, if any.
  std::optional<Slip> feed(double t, double vx, double x);
  // The start of the slip under way, if one is.
  std::optional<double> slipping_since() const { return slipping_ ? std::optional<double>(t_start_) : std::nullopt; }

 private:
  double threshold_;
  bool slipping_ = false;
  double t_start_ = 0, x_start_ = 0;
};

std::vector<Slip> detect_slips(const std::vector<double>& t, const std::vector<double>& vx,
                               const std::vector<double>& x, double threshold);

}  // namespace slipfork
