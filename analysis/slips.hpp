// Slips of the top plate, detected from its velocity series.
#pragma once
#include <vector>

namespace slipfork {

struct Slip {
  double t_start, t_end, size;  // size: plate displacement X(t_end) - X(t_start)
};

// A slip starts at the first sample with V_x above the threshold and ends at
// the first later sample with V_x at or below it. A slip still under way at
// the last sample is not reported (its size is unknown).
std::vector<Slip> detect_slips(const std::vector<double>& t, const std::vector<double>& vx,
                               const std::vector<double>& x, double threshold);

}  // namespace slipfork
