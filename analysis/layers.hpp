// Layer profiles: the mean unwrapped x of the grains in each layer of height
// [z d, z d + d) above the bottom plate.
#pragma once
#include <map>
#include <vector>

namespace slipfork {

struct LayerMean {
  double mean_x = 0;
  int count = 0;
};

// heights: grain centre heights above the bottom plate; x_unwrapped: x plus
// the periodic images crossed times Lx. Layers with no grain are absent.
std::map<int, LayerMean> layer_means(const std::vector<double>& heights, const std::vector<double>& x_unwrapped,
                                     double layer_thickness = 1.0);

struct LayerDifference {
  int layer;
  double dx;
};
// Delta x per layer present in both profiles, in increasing layer order.
std::vector<LayerDifference> layer_differences(const std::map<int, LayerMean>& perturbed,
                                               const std::map<int, LayerMean>& reference);

}  // namespace slipfork
