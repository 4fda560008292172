// The whole dynamical state, in structure-of-arrays form for the hot loops.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace slipfork {

// Nearest periodic image of a separation d for box length l (half = l / 2).
// Coordinates stay within a skin of [0, l), so one correction suffices; a
// compare beats nearbyint, which is a library call on baseline x86-64.
inline double minimum_image(double d, double l, double half) {
  if (d > half) return d - l;
  if (d < -half) return d + l;
  return d;
}

// Wraps a coordinate into [0, l) and counts the image crossed. Grains move
// far less than a box length between builds, so one correction suffices.
inline void wrap_counting_image(double& x, std::int32_t& image, double l) {
  if (x >= l) {
    x -= l;
    ++image;
  } else if (x < 0) {
    x += l;
    --image;
  }
}

// x in [0, l), however far outside it was (the top plate's spheres).
inline double wrap_periodic(double x, double l) { return x - l * std::floor(x / l); }

// The periodic box in x and y; z is bounded by the plates.
struct PeriodicBox {
  double lx, ly;
  // (dx, dy, dz) = x_i - x_j at the nearest image; returns |d|^2.
  double separation(const double* x, const double* y, const double* z, int i, int j, double& dx,
                    double& dy, double& dz) const {
    dx = minimum_image(x[i] - x[j], lx, 0.5 * lx);
    dy = minimum_image(y[i] - y[j], ly, 0.5 * ly);
    dz = z[i] - z[j];
    return dx * dx + dy * dy + dz * dz;
  }
};

// All spheres in one set of arrays: grains first [0, n_grains), then the
// bottom plate's spheres, then the top plate's. Plate spheres carry the
// plate's velocity and no spin; their forces are summed onto the plate.
struct Particles {
  int n_grains = 0, n_bottom = 0, n_top = 0;
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz;
  std::vector<double> radius, inv_mass, inv_inertia;
  // Effective mass of a contact uses inverse masses: 1/M for a plate sphere
  // (its whole plate's mass M), 0 for the fixed bottom plate's.
  std::vector<double> contact_inv_mass;
  std::vector<std::int32_t> image_x, image_y;  // periodic images crossed, grains only

  int total() const { return n_grains + n_bottom + n_top; }
  int first_top() const { return n_grains + n_bottom; }
  void resize(int grains, int bottom, int top);
};

// The top plate: one rigid body translating in x and z.
struct TopPlate {
  double X = 0, Z = 0, VX = 0, VZ = 0;
  double FX = 0, FZ = 0;  // total force of the last evaluation (contacts + loads)
  double mass = 0;
  std::vector<double> offset_x, offset_y;  // sphere centre minus (X, 0); z is Z
};

// The bottom plate: fixed, or (loaded) one rigid body translating in z only.
// Its spheres keep their x and y; sphere k's centre is at z = Z + offset_z[k].
struct BottomPlate {
  bool loaded = false;
  double Z = 0, VZ = 0;
  double FZ = 0;  // total force of the last evaluation (contacts + load), loaded only
  double mass = 0;  // loaded only: the sum of its spheres' masses
  std::vector<double> offset_z;
};

// Small, exactly serialisable generator (xoshiro256**), so the stream does
// not depend on the standard library's implementation.
struct Rng {
  std::array<std::uint64_t, 4> s{};
  explicit Rng(std::uint64_t seed = 0);
  std::uint64_t next();
  double uniform();  // [0, 1)
};

// What the preparation fixes once: sizes, masses, plate geometry.
struct SceneGeometry {
  std::vector<double> grain_radius, grain_mass;
  std::vector<double> bottom_x, bottom_y, bottom_z;
  std::vector<double> top_offset_x, top_offset_y;
  double plate_radius = 0.5;
  double top_mass = 0;
};

// The bottom plate's height: the mean of its spheres' z (a loaded plate's Z
// at construction, a fixed plate's for good).
inline double bottom_plate_height(const SceneGeometry& g) {
  double z = 0;
  for (const double bz : g.bottom_z) z += bz / static_cast<double>(g.bottom_z.size());
  return z;
}

// Everything the future depends on besides the geometry: what a snapshot holds.
struct DynamicState {
  std::int64_t step = 0;
  // grains only
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz;
  std::vector<std::int32_t> image_x, image_y;
  // top plate
  double X = 0, Z = 0, VX = 0, VZ = 0, FX = 0, FZ = 0;
  double anchor0 = 0;  // X_a at t = 0
  // the loaded bottom plate (empty when it is fixed): Z, VZ, FZ, Z at the build
  std::vector<double> bottom_plate;
  // neighbour-list state: positions at the last build and the history springs
  std::vector<double> build_x, build_y, build_z;
  double build_X = 0, build_Z = 0;
  std::vector<std::int32_t> contact_i, contact_j;
  std::vector<double> contact_sx, contact_sy, contact_sz;
  std::array<std::uint64_t, 4> rng{};
};

}  // namespace slipfork
