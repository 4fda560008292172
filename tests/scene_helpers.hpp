// Tiny hand-built scenes for the physics tests: a few grains, optional plate
// spheres, no preparation.
#pragma once
#include <array>
#include <cmath>
#include <vector>

#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "engine/state.hpp"

namespace scene {

using Vec3 = std::array<double, 3>;

inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

// The paper's contact law and dt in a small periodic box with no normal load
// (p0 = 0), so an empty or far-away top plate stays where it is, and a fixed
// bottom plate (its spheres of infinite mass); the drive
// spring is off in a fresh Engine (set_drive_spring is never called).
inline slipfork::Config small_config(double lx, double ly) {
  slipfork::Config c;
  c.box.lx = lx;
  c.box.ly = ly;
  c.load.p0 = 0.0;
  c.drive.vd = 0.0;
  c.plates.bottom = slipfork::BottomPlateMode::Fixed;  // plate spheres of infinite mass
  slipfork::validate(c);
  return c;
}

struct Spheres {
  std::vector<double> radius, mass;                 // grains
  std::vector<double> bottom_x, bottom_y, bottom_z; // fixed plate spheres
  std::vector<double> top_x, top_y;                 // top plate sphere offsets
  double plate_radius = 0.5;
  double top_mass = 1.0;  // > 0 even without top spheres: the plate is integrated
};

// One unit grain and one bottom-plate sphere at (2, 2, 0), nothing else.
inline Spheres grain_on_bottom_sphere() {
  Spheres s;
  s.radius = {0.5};
  s.mass = {1.0};
  s.bottom_x = {2.0};
  s.bottom_y = {2.0};
  s.bottom_z = {0.0};
  return s;
}

inline slipfork::SceneGeometry geometry(const Spheres& s) {
  slipfork::SceneGeometry g;
  g.grain_radius = s.radius;
  g.grain_mass = s.mass;
  g.bottom_x = s.bottom_x;
  g.bottom_y = s.bottom_y;
  g.bottom_z = s.bottom_z;
  g.top_offset_x = s.top_x;
  g.top_offset_y = s.top_y;
  g.plate_radius = s.plate_radius;
  g.top_mass = s.top_mass;
  return g;
}

inline Vec3 position(const slipfork::Particles& p, int i) { return {p.x[i], p.y[i], p.z[i]}; }
inline Vec3 velocity(const slipfork::Particles& p, int i) { return {p.vx[i], p.vy[i], p.vz[i]}; }
inline Vec3 force(const slipfork::Particles& p, int i) { return {p.fx[i], p.fy[i], p.fz[i]}; }
inline Vec3 torque(const slipfork::Particles& p, int i) { return {p.tx[i], p.ty[i], p.tz[i]}; }

inline void set_grain(slipfork::Particles& p, int i, const Vec3& x, const Vec3& v, const Vec3& w = {0, 0, 0}) {
  p.x[i] = x[0];
  p.y[i] = x[1];
  p.z[i] = x[2];
  p.vx[i] = v[0];
  p.vy[i] = v[1];
  p.vz[i] = v[2];
  p.wx[i] = w[0];
  p.wy[i] = w[1];
  p.wz[i] = w[2];
}

}  // namespace scene
