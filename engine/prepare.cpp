#include "engine/prepare.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace slipfork {
namespace {

// Lattice with uniform jitter: disordered, covering the periodic plane.
void plate_spheres(const Config& c, Rng& rng, std::vector<double>& xs, std::vector<double>& ys) {
  const int nx = std::max(1, static_cast<int>(std::lround(c.box.lx / c.plates.spacing)));
  const int ny = std::max(1, static_cast<int>(std::lround(c.box.ly / c.plates.spacing)));
  const double ax = c.box.lx / nx, ay = c.box.ly / ny;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      double x = (i + 0.5) * ax + c.plates.jitter * (rng.uniform() - 0.5);
      double y = (j + 0.5) * ay + c.plates.jitter * (rng.uniform() - 0.5);
      xs.push_back(x - c.box.lx * std::floor(x / c.box.lx));
      ys.push_back(y - c.box.ly * std::floor(y / c.box.ly));
    }
}

}  // namespace

InitialScene make_initial_scene(const Config& c) {
  InitialScene s;
  s.rng = Rng(static_cast<std::uint64_t>(c.seed));
  auto& g = s.geometry;
  const int n = static_cast<int>(c.grains.n);
  const double delta = c.grains.polydispersity;
  double r_max = 0, volume = 0;
  for (int i = 0; i < n; ++i) {
    const double d = 1.0 + delta * (2.0 * s.rng.uniform() - 1.0);
    g.grain_radius.push_back(0.5 * d);
    g.grain_mass.push_back(d * d * d);
    r_max = std::max(r_max, 0.5 * d);
    volume += std::numbers::pi / 6.0 * d * d * d;
  }
  g.plate_radius = 0.5 * c.plates.diameter;
  plate_spheres(c, s.rng, g.bottom_x, g.bottom_y);
  g.bottom_z.assign(g.bottom_x.size(), 0.0);
  plate_spheres(c, s.rng, g.top_offset_x, g.top_offset_y);
  g.top_mass = c.plates.sphere_mass * static_cast<double>(g.top_offset_x.size());

  const double lx = c.box.lx, ly = c.box.ly;
  s.gap = c.box.lz > 0 ? c.box.lz : volume / (c.prep.packing * lx * ly) + 2 * g.plate_radius + 2 * r_max;

  // Random sequential placement, checked against earlier grains through a grid.
  const double cell = 2 * r_max;
  const int nx = std::max(1, static_cast<int>(lx / cell)), ny = std::max(1, static_cast<int>(ly / cell));
  const int nz = std::max(1, static_cast<int>(s.gap / cell));
  std::vector<std::vector<int>> grid(static_cast<std::size_t>(nx) * ny * nz);
  auto cell_of = [&](double x, double y, double z, int& cx, int& cy, int& cz) {
    cx = std::min(nx - 1, static_cast<int>(x / lx * nx));
    cy = std::min(ny - 1, static_cast<int>(y / ly * ny));
    cz = std::clamp(static_cast<int>(z / s.gap * nz), 0, nz - 1);
  };
  for (int i = 0; i < n; ++i) {
    const double r = g.grain_radius[i];
    const double zlo = g.plate_radius + r, zhi = s.gap - g.plate_radius - r;
    bool placed = false;
    for (int attempt = 0; attempt < 100000 && !placed; ++attempt) {
      const double x = lx * s.rng.uniform(), y = ly * s.rng.uniform();
      const double z = zlo + (zhi - zlo) * s.rng.uniform();
      int cx, cy, cz;
      cell_of(x, y, z, cx, cy, cz);
      bool free = true;
      for (int dz = -1; dz <= 1 && free; ++dz) {
        const int zz = cz + dz;
        if (zz < 0 || zz >= nz) continue;
        for (int dy = -1; dy <= 1 && free; ++dy)
          for (int dx = -1; dx <= 1 && free; ++dx) {
            const auto& members = grid[(static_cast<std::size_t>(zz) * ny + (cy + dy + ny) % ny) * nx + (cx + dx + nx) % nx];
            for (const int k : members) {
              const double ddx = minimum_image(x - s.x[k], lx, 0.5 * lx);
              const double ddy = minimum_image(y - s.y[k], ly, 0.5 * ly);
              const double ddz = z - s.z[k];
              const double reach = r + g.grain_radius[k];
              if (ddx * ddx + ddy * ddy + ddz * ddz < reach * reach) {
                free = false;
                break;
              }
            }
          }
      }
      if (!free) continue;
      s.x.push_back(x);
      s.y.push_back(y);
      s.z.push_back(z);
      grid[(static_cast<std::size_t>(cz) * ny + cy) * nx + cx].push_back(i);
      placed = true;
    }
    if (!placed)
      throw InputError("key 'grains.n' = " + std::to_string(n) + ": only " + std::to_string(i) +
                       " grains fit the preparation gap; lower grains.n or raise box.lz");
  }
  // Number grains by height: neighbours then sit close in memory, and they
  // stay close because the flow is laminar (layers slide past each other).
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return s.z[a] < s.z[b]; });
  auto permute = [&](std::vector<double>& v) {
    std::vector<double> out(v.size());
    for (int i = 0; i < n; ++i) out[i] = v[order[i]];
    v.swap(out);
  };
  for (auto* v : {&s.x, &s.y, &s.z, &g.grain_radius, &g.grain_mass}) permute(*v);
  return s;
}

Engine prepare(const Config& config, const PrepProgress& progress) {
  InitialScene scene = make_initial_scene(config);
  Engine engine(config, scene.geometry);
  engine.rng() = scene.rng;
  auto& p = engine.mutable_particles();
  std::copy(scene.x.begin(), scene.x.end(), p.x.begin());
  std::copy(scene.y.begin(), scene.y.end(), p.y.begin());
  std::copy(scene.z.begin(), scene.z.end(), p.z.begin());
  engine.mutable_plate().Z = scene.gap;
  engine.set_drive_spring(false);
  engine.set_viscous_damping(config.prep.damping);
  engine.reset_forces();

  const double load = config.load.p0 * config.box.lx * config.box.ly;
  const auto n = static_cast<double>(config.grains.n);
  const auto check_every = std::max<std::int64_t>(1, std::llround(0.5 / config.run.dt));
  const auto max_steps = std::llround(config.prep.max_time / config.run.dt);
  double ke = 0;
  for (std::int64_t s = 0; s < max_steps; s += check_every) {
    engine.run_steps(check_every);
    const auto& plate = engine.plate();
    const auto& bottom = engine.bottom_plate();
    double plates_ke = 0.5 * plate.mass * (plate.VX * plate.VX + plate.VZ * plate.VZ);
    if (bottom.loaded) plates_ke += 0.5 * bottom.mass * bottom.VZ * bottom.VZ;
    ke = (engine.kinetic_energy() + plates_ke) / n;
    // The plate must carry the load through the grains: at the very start
    // everything is at rest too, but nothing is compressed yet.
    const double contact_fz = plate.FZ + load;
    if (ke < config.prep.ke_per_grain && contact_fz > 0.5 * load) {
      // The stored forces of the last step keep their damping term (of the
      // order of the residual velocities); the trajectory starts from them
      // as they are, which keeps the history springs untouched.
      engine.set_viscous_damping(0.0);
      engine.start_drive();
      return engine;
    }
    if (progress) progress(engine.time(), ke);
  }
  std::ostringstream msg;
  msg << "preparation did not come to rest within prep.max_time = " << config.prep.max_time
      << ": kinetic energy per grain " << ke << " is above prep.ke_per_grain = " << config.prep.ke_per_grain;
  throw SimulationError(msg.str());
}

}  // namespace slipfork
