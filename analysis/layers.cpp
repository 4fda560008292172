#include "analysis/layers.hpp"

#include <cmath>

namespace slipfork {

std::map<int, LayerMean> layer_means(const std::vector<double>& heights, const std::vector<double>& x_unwrapped,
                                     double layer_thickness) {
  std::map<int, double> sums;
  std::map<int, int> counts;
  for (std::size_t i = 0; i < heights.size(); ++i) {
    const int layer = static_cast<int>(std::floor(heights[i] / layer_thickness));
    sums[layer] += x_unwrapped[i];
    ++counts[layer];
  }
  std::map<int, LayerMean> out;
  for (const auto& [layer, sum] : sums) out[layer] = {sum / counts[layer], counts[layer]};
  return out;
}

std::vector<LayerDifference> layer_differences(const std::map<int, LayerMean>& perturbed,
                                               const std::map<int, LayerMean>& reference) {
  std::vector<LayerDifference> out;
  for (const auto& [layer, mean] : perturbed) {
    const auto it = reference.find(layer);
    if (it != reference.end()) out.push_back({layer, mean.mean_x - it->second.mean_x});
  }
  return out;
}

}  // namespace slipfork
