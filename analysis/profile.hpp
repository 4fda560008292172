// Density profile across the fault: the number density of grain centres in
// bins of height above the bottom plate.
#pragma once
#include <cstddef>
#include <vector>

namespace slipfork {

struct DensityProfile {
  double bin = 0;
  std::vector<double> z;        // bin centres, (k + 1/2) bin
  std::vector<int> count;       // grain centres with k bin <= h < (k + 1) bin
  std::vector<double> density;  // count / (area bin)
  std::size_t outside = 0;      // heights below 0 or past the last bin (counted in no bin)
};

// heights: grain centre heights above the bottom plate; width: the top plate's
// height W above it; area: Lx Ly. Bins of width `bin` from 0 cover [0, W): the
// last one ends at the first edge n bin >= W. Edges are k bin as doubles; a
// height exactly on an edge belongs to the bin above it. Sum over bins of
// density * bin = (grains counted) / area. Throws std::invalid_argument when
// bin, width or area is not > 0 and finite, or when there would be more than
// max_bins bins.
DensityProfile density_profile(const std::vector<double>& heights, double width, double area, double bin,
                               std::size_t max_bins = 10'000'000);

}  // namespace slipfork
