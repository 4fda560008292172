// The whole dynamical state, in structure-of-arrays form for the hot loops.
#pragma once
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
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

// The one list of the dynamic state's fields. DynamicState declares its
// members from it, and every reader, writer and copy walks it: the snapshot
// (write, read, checksum, divergence), the solo engine's capture and restore,
// and the batched engine's load and store; so a field added here is handled
// by all of them or fails to build, and a field not listed cannot exist.
// Each list calls F(name) per field, in the snapshot format's order.
//
// Per grain, doubles: the Particles arrays of the same names (grains first).
#define SLIPFORK_GRAIN_MOTION(F) F(x) F(y) F(z) F(vx) F(vy) F(vz) F(wx) F(wy) F(wz) F(fx) F(fy) F(fz) F(tx) F(ty) F(tz)
// Per grain, doubles: its position at the last neighbour-list build.
#define SLIPFORK_GRAIN_BUILD(F) F(build_x) F(build_y) F(build_z)
// Per stored history spring, doubles: the spring.
#define SLIPFORK_CONTACT_SPRINGS(F) F(contact_sx) F(contact_sy) F(contact_sz)
// Per grain, int32: the periodic images crossed (the Particles arrays).
#define SLIPFORK_GRAIN_IMAGES(F) F(image_x) F(image_y)
// Per stored history spring, int32: its pair (grain, partner).
#define SLIPFORK_CONTACT_PAIRS(F) F(contact_i) F(contact_j)
// The top plate's body: the TopPlate members of the same names.
#define SLIPFORK_TOP_PLATE_BODY(F) F(X) F(Z) F(VX) F(VZ) F(FX) F(FZ)
// The drive and the list: X_a at t = 0, the top plate at the last build.
#define SLIPFORK_TOP_PLATE_DRIVE(F) F(anchor0) F(build_X) F(build_Z)
// The loaded bottom plate's body (the BottomPlate members), then its Z at the last build.
#define SLIPFORK_BOTTOM_PLATE_BODY(F) F(Z) F(VZ) F(FZ)
#define SLIPFORK_BOTTOM_PLATE_BUILD(F) F(build_Z)

#define SLIPFORK_DECLARE_DOUBLES(name) std::vector<double> name;
#define SLIPFORK_DECLARE_INT32S(name) std::vector<std::int32_t> name;
#define SLIPFORK_DECLARE_DOUBLE(name) double name = 0;

// A loaded bottom plate's state.
struct BottomPlateState {
  SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_DECLARE_DOUBLE)
  SLIPFORK_BOTTOM_PLATE_BUILD(SLIPFORK_DECLARE_DOUBLE)
};

// Everything the future depends on besides the geometry: what a snapshot holds.
struct DynamicState {
  std::int64_t step = 0;
  SLIPFORK_GRAIN_MOTION(SLIPFORK_DECLARE_DOUBLES)
  SLIPFORK_GRAIN_BUILD(SLIPFORK_DECLARE_DOUBLES)
  SLIPFORK_CONTACT_SPRINGS(SLIPFORK_DECLARE_DOUBLES)
  SLIPFORK_GRAIN_IMAGES(SLIPFORK_DECLARE_INT32S)
  SLIPFORK_CONTACT_PAIRS(SLIPFORK_DECLARE_INT32S)
  SLIPFORK_TOP_PLATE_BODY(SLIPFORK_DECLARE_DOUBLE)
  SLIPFORK_TOP_PLATE_DRIVE(SLIPFORK_DECLARE_DOUBLE)
  std::optional<BottomPlateState> bottom_plate;  // none when the bottom plate is fixed
  std::array<std::uint64_t, 4> rng{};
};

// Walks a state's fields in the one list's order:
// arrays(name, vector) for the per-grain and per-spring arrays, then
// top_plate(name, double) and bottom_plate(name, double) for the scalars (the
// latter only when the bottom plate is loaded).
template <class State, class Arrays, class TopPlateScalars, class BottomPlateScalars>
void for_each_field(State& s, Arrays&& arrays, TopPlateScalars&& top_plate, BottomPlateScalars&& bottom_plate) {
#define SLIPFORK_VISIT_ARRAY(name) arrays(#name, s.name);
  SLIPFORK_GRAIN_MOTION(SLIPFORK_VISIT_ARRAY)
  SLIPFORK_GRAIN_BUILD(SLIPFORK_VISIT_ARRAY)
  SLIPFORK_CONTACT_SPRINGS(SLIPFORK_VISIT_ARRAY)
  SLIPFORK_GRAIN_IMAGES(SLIPFORK_VISIT_ARRAY)
  SLIPFORK_CONTACT_PAIRS(SLIPFORK_VISIT_ARRAY)
#undef SLIPFORK_VISIT_ARRAY
#define SLIPFORK_VISIT_TOP(name) top_plate(#name, s.name);
  SLIPFORK_TOP_PLATE_BODY(SLIPFORK_VISIT_TOP)
  SLIPFORK_TOP_PLATE_DRIVE(SLIPFORK_VISIT_TOP)
#undef SLIPFORK_VISIT_TOP
  if (s.bottom_plate) {
#define SLIPFORK_VISIT_BOTTOM(name) bottom_plate(#name, s.bottom_plate->name);
    SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_VISIT_BOTTOM)
    SLIPFORK_BOTTOM_PLATE_BUILD(SLIPFORK_VISIT_BOTTOM)
#undef SLIPFORK_VISIT_BOTTOM
  }
}

// The bytes of a state's arrays: nearly all of what a copy of it holds.
inline std::size_t array_bytes(const DynamicState& s) {
  std::size_t bytes = 0;
  for_each_field(
      s, [&bytes](const char*, const auto& values) { bytes += values.size() * sizeof(values[0]); },
      [](const char*, double) {}, [](const char*, double) {});
  return bytes;
}

}  // namespace slipfork
