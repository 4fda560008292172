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

std::vector<LayerDifference> layer_displacements(const std::vector<double>& perturbed_heights,
                                                 const std::vector<double>& perturbed_x,
                                                 const std::vector<double>& reference_x, double layer_thickness) {
  std::vector<double> dx(perturbed_x.size());
  for (std::size_t i = 0; i < dx.size(); ++i) dx[i] = perturbed_x[i] - reference_x.at(i);
  std::vector<LayerDifference> out;
  for (const auto& [layer, mean] : layer_means(perturbed_heights, dx, layer_thickness)) out.push_back({layer, mean.mean_x});
  return out;
}

}  // namespace slipfork
