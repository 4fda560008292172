// Seeded preparation of the scene: plates, random grains in a tall gap,
// compression under P0 with no drive until the packing is at rest.
#pragma once
#include <functional>

#include "engine/engine.hpp"

namespace slipfork {

// Plates and grain sizes from the seed, with grains placed at random
// without overlap in the preparation gap.
struct InitialScene {
  SceneGeometry geometry;
  std::vector<double> x, y, z;
  double gap = 0;  // top plate height
  Rng rng{0};
};
InitialScene make_initial_scene(const Config& config);

using PrepProgress = std::function<void(double time, double ke_per_grain)>;
// The engine at t = 0 of the driven trajectory (spring attached, unstretched).
Engine prepare(const Config& config, const PrepProgress& progress = {});

}  // namespace slipfork
