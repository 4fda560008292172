// An undamped crystal for the order of velocity Verlet: layers of nc x nc
// grains, each in the hollow of four below and four above (body-centred
// tetragonal, lateral spacing a = 1.05), between plates of nc x nc spheres on
// the same lattice (the bottom one fixed), under P0 = 1, at its exact static equilibrium (the
// construction of "undamped frictionless packing conserves energy" in
// test_physics.cpp), with small random thermal velocities. gamma_n =
// gamma_t = 0 and no drive (the anchor never moves), so the dynamics conserve
// the total energy; velocity Verlet conserves instead a modified energy
// E - S + O(h^4), S = (h^2/8) sum |F|^2/m, so max_t |E(t) - E(0)| over a fixed
// time scales as h^2. No contact opens (displacements ~2e-5 against overlaps
// ~3e-4), so the system is linear and the scaling clean.
//
// mu = 0: frictionless; mu large (1e6): the tangential springs stick for the
// whole run (never capped), so they and the grain rotations are in play too.
// Shared by tests/test_verlet_order.cpp and bench/bench_accuracy.cpp.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "engine/config.hpp"
#include "engine/engine.hpp"
#include "engine/state.hpp"

namespace slipfork::verlet {

struct LatticeRun {
  double max_energy_error = 0;  // max over the steps of |E(t) - E(0)|
  double energy = 0;            // E(0)
  double thermal = 0;           // kinetic energy at t = 0
  std::int64_t steps = 0;
};

// Runs the crystal for `duration` at step h, sampling E every step.
inline LatticeRun lattice_energy_error(double h, double duration, double mu, int nc = 4, int layers = 3,
                                       double v_th = 1e-3, std::uint64_t seed = 12345) {
  const double a = 1.05, L = nc * a;
  Config cfg;
  cfg.box.lx = L;
  cfg.box.ly = L;
  cfg.load.p0 = 1.0;
  cfg.drive.vd = 0.0;
  cfg.contact.gamma_n = 0.0;
  cfg.contact.gamma_t = 0.0;
  cfg.contact.mu = mu;
  cfg.plates.bottom = BottomPlateMode::Fixed;
  cfg.run.dt = h;
  validate(cfg);
  const double kn = cfg.contact.kn;
  // equilibrium: contact distance r = 1 - f/kn, layer spacing H = sqrt(r^2 - a^2/2)
  double r = 1, H = 0;
  for (int it = 0; it < 100; ++it) {
    H = std::sqrt(r * r - a * a / 2);
    const double f = cfg.load.p0 * L * L / (nc * nc) / (4 * H / r);
    r = 1 - f / kn;
  }
  SceneGeometry g;
  for (int k = 0; k < layers * nc * nc; ++k) {
    g.grain_radius.push_back(0.5);
    g.grain_mass.push_back(1.0);
  }
  // the top plate sits in the hollows of the last layer
  const double top_off = layers % 2 == 1 ? 0.5 : 0.0;
  for (int j = 0; j < nc; ++j)
    for (int i = 0; i < nc; ++i) {
      g.bottom_x.push_back((i + 0.5) * a);
      g.bottom_y.push_back((j + 0.5) * a);
      g.bottom_z.push_back(0.0);
      g.top_offset_x.push_back((i + top_off) * a);
      g.top_offset_y.push_back((j + top_off) * a);
    }
  g.plate_radius = 0.5;
  g.top_mass = nc * nc;
  Engine engine(cfg, g);
  Particles& p = engine.mutable_particles();
  Rng rng(seed);
  int n = 0;
  for (int l = 1; l <= layers; ++l)
    for (int j = 0; j < nc; ++j)
      for (int i = 0; i < nc; ++i, ++n) {
        const double off = l % 2 == 1 ? 0.0 : 0.5;
        p.x[n] = (i + off) * a;
        p.y[n] = (j + off) * a;
        p.z[n] = l * H;
        p.vx[n] = v_th * (2 * rng.uniform() - 1);
        p.vy[n] = v_th * (2 * rng.uniform() - 1);
        p.vz[n] = v_th * (2 * rng.uniform() - 1);
        p.wx[n] = p.wy[n] = p.wz[n] = 0.0;
      }
  engine.mutable_plate().Z = (layers + 1) * H;
  engine.start_drive();  // spring attached, unstretched; vd = 0
  engine.reset_forces();
  LatticeRun out;
  out.energy = engine.total_energy();
  out.thermal = engine.kinetic_energy();
  out.steps = std::llround(duration / h);
  for (std::int64_t k = 0; k < out.steps; ++k) {
    engine.step();
    out.max_energy_error = std::max(out.max_energy_error, std::fabs(engine.total_energy() - out.energy));
  }
  return out;
}

// Least-squares slope of log y against log x.
inline double log_log_slope(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double lx = std::log(x[i]), ly = std::log(y[i]);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

}  // namespace slipfork::verlet
