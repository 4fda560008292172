#include "engine/engine.hpp"
#include "engine/isa.hpp"

#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>

namespace slipfork {
namespace {

using Clock = std::chrono::steady_clock;
// The seconds from t to now, t moved to now; 0 and no clock read when the
// phases are not timed.
double seconds_since(Clock::time_point& t, bool timed) {
  if (!timed) return 0;
  const auto now = Clock::now();
  const double s = std::chrono::duration<double>(now - t).count();
  t = now;
  return s;
}


// Whether every a[i] is at most 1e300 in magnitude (a NaN is not).
SLIPFORK_KERNEL_BODY bool all_bounded_body(int n, const double* __restrict a) {
  double out = 0;
  for (int i = 0; i < n; ++i) out = std::fabs(a[i]) <= 1e300 ? out : 1.0;
  return out == 0;
}
SLIPFORK_ISA_DISPATCH(bool, all_bounded, (int n, const double* a), (n, a))

// Where the grains were (at a build or a refresh), and the square of how far
// they may go from there.
struct MovedFrom {
  const double *x, *y, *z;
  double limit;
};
// Whether some grain is further than sqrt(limit) from where it was at the
// list's build, and at the near pairs' refresh.
struct GrainsMoved {
  bool from_build, from_near;
};

// Velocity Verlet's first half for the grains: v and omega kicked by half a
// step of their forces and torques, the positions drifted by the kicked v,
// element by element; in the same pass, how far the drifted positions are
// from the build's (bx, by, bz) and the refresh's (nx, ny, nz).
// max(d^2) > limit is any(d^2 > limit) (a NaN counts in neither), and GCC
// vectorises this select, not a max or an or of bools. TestBuild false leaves
// the build's test out (from_build false), where the caller knows it cannot
// fire unless the refresh's does.
template <bool TestBuild>
__attribute__((always_inline)) inline GrainsMoved kick_drift_of(Particles& p, double hdt, double dt,
                                                                const MovedFrom& build, const MovedFrom& near) {
  const int ng = p.n_grains;
  const double* __restrict bx = build.x;
  const double* __restrict by = build.y;
  const double* __restrict bz = build.z;
  const double* __restrict nx = near.x;
  const double* __restrict ny = near.y;
  const double* __restrict nz = near.z;
  const double build_limit = build.limit, near_limit = near.limit;
  double far_build = 0, far_near = 0;
  double* __restrict x = p.x.data();
  double* __restrict y = p.y.data();
  double* __restrict z = p.z.data();
  double* __restrict vx = p.vx.data();
  double* __restrict vy = p.vy.data();
  double* __restrict vz = p.vz.data();
  double* __restrict wx = p.wx.data();
  double* __restrict wy = p.wy.data();
  double* __restrict wz = p.wz.data();
  const double* __restrict fx = p.fx.data();
  const double* __restrict fy = p.fy.data();
  const double* __restrict fz = p.fz.data();
  const double* __restrict tx = p.tx.data();
  const double* __restrict ty = p.ty.data();
  const double* __restrict tz = p.tz.data();
  const double* __restrict im = p.inv_mass.data();
  const double* __restrict ii = p.inv_inertia.data();
  // distinct arrays: spare GCC its alias checks, which it gives up on past ten
#pragma GCC ivdep
  for (int i = 0; i < ng; ++i) {
    const double dtfm = hdt * im[i];
    vx[i] += dtfm * fx[i];
    vy[i] += dtfm * fy[i];
    vz[i] += dtfm * fz[i];
    x[i] += dt * vx[i];
    y[i] += dt * vy[i];
    z[i] += dt * vz[i];
    const double dtir = hdt * ii[i];
    wx[i] += dtir * tx[i];
    wy[i] += dtir * ty[i];
    wz[i] += dtir * tz[i];
    if constexpr (TestBuild) {  // moved_from repeats this expression: the two must stay the same
      const double bdx = x[i] - bx[i], bdy = y[i] - by[i], bdz = z[i] - bz[i];
      far_build = bdx * bdx + bdy * bdy + bdz * bdz > build_limit ? 1.0 : far_build;
    }
    const double ndx = x[i] - nx[i], ndy = y[i] - ny[i], ndz = z[i] - nz[i];
    far_near = ndx * ndx + ndy * ndy + ndz * ndz > near_limit ? 1.0 : far_near;
  }
  return {far_build != 0, far_near != 0};
}
// build.x null: without the build's test.
SLIPFORK_KERNEL_BODY GrainsMoved kick_drift_grains_body(Particles& p, double hdt, double dt, const MovedFrom& build,
                                                        const MovedFrom& near) {
  return build.x ? kick_drift_of<true>(p, hdt, dt, build, near) : kick_drift_of<false>(p, hdt, dt, build, near);
}
SLIPFORK_ISA_DISPATCH(GrainsMoved, kick_drift_grains,
                      (Particles & p, double hdt, double dt, const MovedFrom& build, const MovedFrom& near),
                      (p, hdt, dt, build, near))

// The build's test of kick_drift_grains alone, on the drifted positions: the
// same expression, so the same answer. (One inline helper for both measured
// slower in the drift, through its register allocation, so it is written twice.)
SLIPFORK_KERNEL_BODY bool moved_from_body(const Particles& p, const MovedFrom& from) {
  const double* __restrict x = p.x.data();
  const double* __restrict y = p.y.data();
  const double* __restrict z = p.z.data();
  const double* __restrict bx = from.x;
  const double* __restrict by = from.y;
  const double* __restrict bz = from.z;
  double far = 0;
  for (int i = 0; i < p.n_grains; ++i) {
    const double bdx = x[i] - bx[i], bdy = y[i] - by[i], bdz = z[i] - bz[i];
    far = bdx * bdx + bdy * bdy + bdz * bdz > from.limit ? 1.0 : far;
  }
  return far != 0;
}
SLIPFORK_ISA_DISPATCH(bool, moved_from, (const Particles& p, const MovedFrom& from), (p, from))

// Velocity Verlet's closing half kick for the grains, in one pass with what
// reads the same elements: with Damped, the viscous damping first (force less
// g m v, torque less g I omega); and the guard's bound, whether every
// position, velocity and spin is at most 1e300 in magnitude (a NaN is not).
template <bool Damped>
SLIPFORK_KERNEL_BODY bool kick_closing_body(Particles& p, double hdt, double g) {
  const int ng = p.n_grains;
  const double* __restrict x = p.x.data();
  const double* __restrict y = p.y.data();
  const double* __restrict z = p.z.data();
  double* __restrict vx = p.vx.data();
  double* __restrict vy = p.vy.data();
  double* __restrict vz = p.vz.data();
  double* __restrict wx = p.wx.data();
  double* __restrict wy = p.wy.data();
  double* __restrict wz = p.wz.data();
  double* __restrict fx = p.fx.data();
  double* __restrict fy = p.fy.data();
  double* __restrict fz = p.fz.data();
  double* __restrict tx = p.tx.data();
  double* __restrict ty = p.ty.data();
  double* __restrict tz = p.tz.data();
  const double* __restrict im = p.inv_mass.data();
  const double* __restrict ii = p.inv_inertia.data();
  double unbounded = 0;  // a select GCC vectorises, where it would not an or of bools
#pragma GCC ivdep
  for (int i = 0; i < ng; ++i) {
    if constexpr (Damped) {
      const double m = 1.0 / im[i], inertia = 1.0 / ii[i];
      fx[i] -= g * m * vx[i];
      fy[i] -= g * m * vy[i];
      fz[i] -= g * m * vz[i];
      tx[i] -= g * inertia * wx[i];
      ty[i] -= g * inertia * wy[i];
      tz[i] -= g * inertia * wz[i];
    }
    const double dtfm = hdt * im[i];
    vx[i] += dtfm * fx[i];
    vy[i] += dtfm * fy[i];
    vz[i] += dtfm * fz[i];
    const double dtir = hdt * ii[i];
    wx[i] += dtir * tx[i];
    wy[i] += dtir * ty[i];
    wz[i] += dtir * tz[i];
    const double bound = 1e300;
    const bool bounded = (std::fabs(x[i]) <= bound) & (std::fabs(y[i]) <= bound) & (std::fabs(z[i]) <= bound) &
                         (std::fabs(vx[i]) <= bound) & (std::fabs(vy[i]) <= bound) & (std::fabs(vz[i]) <= bound) &
                         (std::fabs(wx[i]) <= bound) & (std::fabs(wy[i]) <= bound) & (std::fabs(wz[i]) <= bound);
    unbounded = bounded ? unbounded : 1.0;
  }
  return unbounded == 0;
}
// Damped where the rate g is positive.
SLIPFORK_KERNEL_BODY bool kick_grains_closing_body(Particles& p, double hdt, double g) {
  return g > 0 ? kick_closing_body<true>(p, hdt, g) : kick_closing_body<false>(p, hdt, g);
}
SLIPFORK_ISA_DISPATCH(bool, kick_grains_closing, (Particles & p, double hdt, double g), (p, hdt, g))

// The top plate's spheres where the plate is (X, Z), moving with it: the
// plate's offsets, x wrapped into the box. A kernel of its own so that the
// wrap's division and floor are vector instructions, not a libm call per sphere.
SLIPFORK_KERNEL_BODY void place_top_spheres_body(int n, const double* __restrict offset_x,
                                                 const double* __restrict offset_y, double X, double Z, double VX,
                                                 double VZ, double lx, double* __restrict x, double* __restrict y,
                                                 double* __restrict z, double* __restrict vx, double* __restrict vz) {
  for (int k = 0; k < n; ++k) {
    x[k] = wrap_periodic(offset_x[k] + X, lx);
    y[k] = offset_y[k];
    z[k] = Z;
    vx[k] = VX;
    vz[k] = VZ;
  }
}
SLIPFORK_ISA_DISPATCH(void, place_top_spheres,
                      (int n, const double* offset_x, const double* offset_y, double X, double Z, double VX, double VZ,
                       double lx, double* x, double* y, double* z, double* vx, double* vz),
                      (n, offset_x, offset_y, X, Z, VX, VZ, lx, x, y, z, vx, vz))

}  // namespace

void Particles::resize(int grains, int bottom, int top) {
  n_grains = grains;
  n_bottom = bottom;
  n_top = top;
  const int n = total();
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius,
                  &inv_mass, &inv_inertia, &contact_inv_mass})
    v->assign(n, 0.0);
  image_x.assign(grains, 0);
  image_y.assign(grains, 0);
}

Rng::Rng(std::uint64_t seed) {
  // splitmix64 expands the seed into the four words of state
  for (auto& word : s) {
    seed += 0x9e3779b97f4a7c15ULL;
    std::uint64_t z = seed;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    word = z ^ (z >> 31);
  }
}

std::uint64_t Rng::next() {
  auto rotl = [](std::uint64_t v, int k) { return (v << k) | (v >> (64 - k)); };
  const std::uint64_t result = rotl(s[1] * 5, 7) * 9;
  const std::uint64_t t = s[1] << 17;
  s[2] ^= s[0];
  s[3] ^= s[1];
  s[1] ^= s[2];
  s[0] ^= s[3];
  s[2] ^= t;
  s[3] = rotl(s[3], 45);
  return result;
}

double Rng::uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

StabilityReport stability(const Config& c) {
  // Lightest grain; a pair's reduced mass is half of it. Tangentially the
  // contact point of a sphere has inverse mass 1/m + r^2/I = 3.5/m each.
  const double m_min = std::pow(1.0 - c.grains.polydispersity, 3);
  const double omega_n2 = 2.0 * c.contact.kn / m_min;
  const double omega_t2 = 7.0 * c.kt_resolved() / m_min;
  const double omega_max = std::sqrt(std::max(omega_n2, omega_t2));
  return {std::numbers::pi / std::sqrt(omega_n2), 2.0 / omega_max};
}

Engine::Engine(const Config& config, SceneGeometry geometry)
    : config_(config), geometry_(std::move(geometry)), rng_(static_cast<std::uint64_t>(config.seed)) {
  law_ = {config.contact.kn, config.kt_resolved(), config.contact.gamma_n, config.contact.gamma_t,
          config.contact.mu};
  box_ = {config.box.lx, config.box.ly};
  dt_ = config.run.dt;
  skin_ = config.neighbour.skin;
  // Half the margin is the displacement that forces a refresh: small enough
  // that only part of the listed pairs are near, large enough that a refresh
  // (a pass over the whole list) is rare; kNearMarginPerSkin is the fastest
  // such margin measured (bench_engine's near_pairs and near_refreshes:
  // docs/benchmarks.md).
  near_margin_ = kNearMarginPerSkin * skin_;
  near_limit_ = 0.25 * near_margin_ * near_margin_;
  kd_ = config.drive.kd;
  vd_ = config.drive.vd;
  load_force_ = config.load.p0 * box_.lx * box_.ly;
  overlap_guard_sq_ = (1.0 - config.guard.max_overlap) * (1.0 - config.guard.max_overlap);

  const auto& g = geometry_;
  const int ng = static_cast<int>(g.grain_radius.size());
  const int nb = static_cast<int>(g.bottom_x.size());
  const int nt = static_cast<int>(g.top_offset_x.size());
  p_.resize(ng, nb, nt);
  for (int i = 0; i < ng; ++i) {
    p_.radius[i] = g.grain_radius[i];
    p_.inv_mass[i] = 1.0 / g.grain_mass[i];
    p_.contact_inv_mass[i] = p_.inv_mass[i];
    p_.inv_inertia[i] = 1.0 / (0.4 * g.grain_mass[i] * g.grain_radius[i] * g.grain_radius[i]);
  }
  for (int k = 0; k < nb; ++k) {
    const int i = ng + k;
    p_.x[i] = g.bottom_x[k];
    p_.y[i] = g.bottom_y[k];
    p_.z[i] = g.bottom_z[k];
    p_.radius[i] = g.plate_radius;
    p_.contact_inv_mass[i] = 0.0;  // fixed plate: infinite mass (loaded: below)
  }
  bottom_.Z = bottom_plate_height(g);
  if (config.plates.bottom == BottomPlateMode::Loaded) {
    bottom_.loaded = true;
    bottom_.mass = config.plates.sphere_mass * nb;
    bottom_.offset_z.resize(nb);
    for (int k = 0; k < nb; ++k) {
      bottom_.offset_z[k] = g.bottom_z[k] - bottom_.Z;
      p_.contact_inv_mass[ng + k] = 1.0 / bottom_.mass;
    }
    place_bottom_plate();
  }
  for (int k = 0; k < nt; ++k) {
    const int i = p_.first_top() + k;
    p_.radius[i] = g.plate_radius;
    p_.contact_inv_mass[i] = 1.0 / g.top_mass;
  }
  plate_.mass = g.top_mass;
  plate_.offset_x = g.top_offset_x;
  plate_.offset_y = g.top_offset_y;
  build_x_.assign(ng, 0.0);
  build_y_.assign(ng, 0.0);
  build_z_.assign(ng, 0.0);
  near_x_.assign(ng, 0.0);
  near_y_.assign(ng, 0.0);
  near_z_.assign(ng, 0.0);
}

double Engine::anchor() const { return anchor0_ + vd_ * time(); }

void Engine::start_drive() {
  step_ = 0;
  anchor0_ = plate_.X;
  spring_on_ = true;
}

void Engine::place_top_plate() {
  const int first = p_.first_top();
  place_top_spheres(p_.n_top, plate_.offset_x.data(), plate_.offset_y.data(), plate_.X, plate_.Z, plate_.VX,
                    plate_.VZ, box_.lx, p_.x.data() + first, p_.y.data() + first, p_.z.data() + first,
                    p_.vx.data() + first, p_.vz.data() + first);
}

void Engine::place_bottom_plate() {
  if (!bottom_.loaded) return;
  const int first = p_.n_grains;
  for (int k = 0; k < p_.n_bottom; ++k) {
    p_.z[first + k] = bottom_.Z + bottom_.offset_z[k];
    p_.vz[first + k] = bottom_.VZ;
  }
}

double Engine::build_limit() const { return 0.25 * skin_ * skin_; }  // (skin/2)^2

bool Engine::needs_rebuild(bool grains_moved) const {
  const double limit = build_limit();
  const double dX = plate_.X - build_X_, dZ = plate_.Z - build_Z_;
  if (dX * dX + dZ * dZ > limit) return true;
  const double dZb = bottom_.Z - build_Zb_;
  if (bottom_.loaded && dZb * dZb > limit) return true;
  return grains_moved;
}

void Engine::rebuild() {
  store_springs();  // the build carries the list's springs over
  near_valid_ = false;
  for (int i = 0; i < p_.n_grains; ++i) {
    wrap_counting_image(p_.x[i], p_.image_x[i], box_.lx);
    wrap_counting_image(p_.y[i], p_.image_y[i], box_.ly);
  }
  build_x_.assign(p_.x.begin(), p_.x.begin() + p_.n_grains);
  build_y_.assign(p_.y.begin(), p_.y.begin() + p_.n_grains);
  build_z_.assign(p_.z.begin(), p_.z.begin() + p_.n_grains);
  build_X_ = plate_.X;
  build_Z_ = plate_.Z;
  build_Zb_ = bottom_.Z;
  list_.build(p_, box_, skin_);
  batch_.prepare(list_, p_, overlap_guard_sq_, near_margin_);
}

bool Engine::near_moved(bool grains_moved) const {
  const double dX = plate_.X - near_X_, dZ = plate_.Z - near_Z_;
  if (dX * dX + dZ * dZ > near_limit_) return true;
  const double dZb = bottom_.Z - near_Zb_;
  if (bottom_.loaded && dZb * dZb > near_limit_) return true;
  return grains_moved;
}

void Engine::refresh_near() {
  store_springs();
  batch_.refresh_near(list_, box_, p_);
  const int ng = p_.n_grains;
  std::copy_n(p_.x.begin(), ng, near_x_.begin());
  std::copy_n(p_.y.begin(), ng, near_y_.begin());
  std::copy_n(p_.z.begin(), ng, near_z_.begin());
  near_X_ = plate_.X;
  near_Z_ = plate_.Z;
  near_Zb_ = bottom_.Z;
  near_valid_ = true;
  // While every grain is within half the margin of here (the refresh's test),
  // it is within d + margin / 2 of its build position, d the farthest any
  // grain is from it now. Where that stays below half the skin (with room for
  // rounding), the build's test cannot fire before the refresh's does.
  double farthest_sq = 0;
  for (int i = 0; i < ng; ++i) {
    const double dx = near_x_[i] - build_x_[i], dy = near_y_[i] - build_y_[i], dz = near_z_[i] - build_z_[i];
    farthest_sq = std::max(farthest_sq, dx * dx + dy * dy + dz * dz);
  }
  build_test_needed_ = !(std::sqrt(farthest_sq) + 0.5 * near_margin_ < 0.5 * skin_ * (1 - 1e-9));
  springs_stored_ = true;
  ++near_refreshes_;
}

void Engine::set_near_margin(double margin) {
  near_margin_ = margin;
  near_limit_ = 0.25 * margin * margin;
  store_springs();
  near_valid_ = false;
  batch_.prepare(list_, p_, overlap_guard_sq_, near_margin_);  // the slot tables hold the margin
}

void Engine::store_springs() const {
  if (near_valid_ && !springs_stored_) batch_.store_near_springs(list_);
  springs_stored_ = true;
}

void Engine::compute_forces(bool grains_moved_from_near) {
  if (!near_valid_ || near_moved(grains_moved_from_near)) refresh_near();
  const PairTable near = batch_.near_table();
  bool too_close = false;
  const std::size_t n = select_contacts(near, box_, p_, batch_, too_close);
  evaluate_contacts(law_, dt_, n, batch_, p_, near.sx, near.sy, near.sz, too_close);
  springs_stored_ = false;
  overlap_flag_ = too_close;
  accumulate_contacts(n, batch_, p_);
}

void Engine::sum_plate_forces() {
  double sum_x = 0, sum_z = 0;
  const int first = p_.first_top();
  for (int k = 0; k < p_.n_top; ++k) {
    sum_x += p_.fx[first + k];
    sum_z += p_.fz[first + k];
  }
  plate_.FX = sum_x + (spring_on_ ? -kd_ * (plate_.X - anchor()) : 0.0);
  plate_.FZ = sum_z - load_force_;
  if (bottom_.loaded) {
    double bottom_z = 0;
    for (int k = 0; k < p_.n_bottom; ++k) bottom_z += p_.fz[p_.n_grains + k];
    bottom_.FZ = bottom_z + load_force_;
  }
  if (forcing_) {
    double extra_x = 0, extra_z = 0;
    forcing_(step_, extra_x, extra_z);
    plate_.FX += extra_x;
    plate_.FZ += extra_z;
    if (forcing_bottom_) bottom_.FZ -= extra_z;
  }
}

// The plates' share of the viscous damping; the grains' is in the closing kick.
void Engine::damp_plates() {
  const double g = viscous_damping_;
  plate_.FX -= g * plate_.mass * plate_.VX;
  plate_.FZ -= g * plate_.mass * plate_.VZ;
  if (bottom_.loaded) bottom_.FZ -= g * bottom_.mass * bottom_.VZ;
}

void Engine::reset_forces() {
  place_top_plate();
  place_bottom_plate();
  rebuild();
  std::fill(list_.shear_x().begin(), list_.shear_x().end(), 0.0);
  std::fill(list_.shear_y().begin(), list_.shear_y().end(), 0.0);
  std::fill(list_.shear_z().begin(), list_.shear_z().end(), 0.0);
  compute_forces(false);  // the build left the near pairs to refresh
  sum_plate_forces();
}

// Half kick of the plates' velocities.
void Engine::kick_plates(double hdt) {
  plate_.VX += hdt * plate_.FX / plate_.mass;
  plate_.VZ += hdt * plate_.FZ / plate_.mass;
  if (bottom_.loaded) bottom_.VZ += hdt * bottom_.FZ / bottom_.mass;
}

void Engine::step() {
  const bool timed = time_phases_;
  Clock::time_point clock;
  if (timed) clock = Clock::now();
  const double dt = dt_, hdt = 0.5 * dt_;  // locals: the stores below cannot alias them
  const MovedFrom build{build_x_.data(), build_y_.data(), build_z_.data(), build_limit()};
  const bool test_build = build_test_needed_ || !near_valid_;
  GrainsMoved moved = kick_drift_grains(p_, hdt, dt, test_build ? build : MovedFrom{},
                                        {near_x_.data(), near_y_.data(), near_z_.data(), near_limit_});
  // Without the build's test, a grain can be past its bound only where the refresh's test fired.
  if (!test_build && moved.from_near) moved.from_build = moved_from(p_, build);
  kick_plates(hdt);
  plate_.X += dt * plate_.VX;
  plate_.Z += dt * plate_.VZ;
  if (bottom_.loaded) {
    bottom_.Z += dt * bottom_.VZ;
    place_bottom_plate();
  }
  ++step_;
  place_top_plate();
  times_.integration += seconds_since(clock, timed);

  if (needs_rebuild(moved.from_build)) rebuild();
  times_.neighbours += seconds_since(clock, timed);

  compute_forces(moved.from_near);
  times_.contacts += seconds_since(clock, timed);

  sum_plate_forces();
  if (viscous_damping_ > 0) damp_plates();
  const bool bounded = kick_grains_closing(p_, hdt, viscous_damping_);
  kick_plates(hdt);
  check_guard(bounded);
  times_.integration += seconds_since(clock, timed);
}

void Engine::check_guard(bool grains_bounded) const {
  // One cheap sum per step; only a non-finite sum pays for the search.
  // Cheaper still, first: when every value is at most 1e300 in magnitude
  // (the closing kick's test), the sum of these 9 n + 4 values is finite
  // for certain (n < 10^6).
  const int ng = p_.n_grains;
  if (!overlap_flag_ && ng < 1000000 && grains_bounded) {
    const double plate[] = {plate_.X, plate_.Z, plate_.VX, plate_.VZ, bottom_.Z, bottom_.VZ};
    if (all_bounded(6, plate)) return;
  }
  double sum = plate_.X + plate_.Z + plate_.VX + plate_.VZ + bottom_.Z + bottom_.VZ;
  for (int i = 0; i < ng; ++i) sum += p_.x[i] + p_.vx[i] + p_.vz[i] + p_.wx[i] + p_.y[i] + p_.z[i] + p_.vy[i] + p_.wy[i] + p_.wz[i];
  if (!std::isfinite(sum)) {
    const std::pair<const char*, const std::vector<double>*> fields[] = {
        {"x", &p_.x}, {"y", &p_.y}, {"z", &p_.z}, {"vx", &p_.vx}, {"vy", &p_.vy}, {"vz", &p_.vz},
        {"wx", &p_.wx}, {"wy", &p_.wy}, {"wz", &p_.wz}};
    // Positions first: a bad value reaches its neighbours' velocities in
    // the same step, but their positions only in the next one.
    for (const auto& [name, values] : fields)
      for (int i = 0; i < ng; ++i)
        if (!std::isfinite((*values)[i])) {
          std::ostringstream msg;
          msg << "step " << step_ << ": grain " << i << " has non-finite " << name << " = " << (*values)[i];
          throw SimulationError(msg.str());
        }
    std::ostringstream msg;
    msg << "step " << step_ << ": a plate has a non-finite position or velocity";
    throw SimulationError(msg.str());
  }
  if (!overlap_flag_) return;
  const auto& row = list_.row_start();
  const auto& partner = list_.partner();
  for (int i = 0; i < ng; ++i)
    for (int k = row[i]; k < row[i + 1]; ++k) {
      const int j = partner[k];
      double dx, dy, dz;
      const double rsq = box_.separation(p_.x.data(), p_.y.data(), p_.z.data(), i, j, dx, dy, dz);
      const double radsum = p_.radius[i] + p_.radius[j];
      if (rsq < overlap_guard_sq_ * radsum * radsum) {
        std::ostringstream msg;
        msg << "step " << step_ << ": grain " << i << " overlaps "
            << (j < ng ? "grain " : "plate sphere ") << j << " by " << (radsum - std::sqrt(rsq)) / radsum
            << " of the pair's mean diameter, above guard.max_overlap = " << config_.guard.max_overlap
            << " (dt too large or load too high?)";
        throw SimulationError(msg.str());
      }
    }
}

double Engine::kinetic_energy() const {
  double e = 0;
  for (int i = 0; i < p_.n_grains; ++i) {
    const double m = 1.0 / p_.inv_mass[i], inertia = 1.0 / p_.inv_inertia[i];
    e += 0.5 * m * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]) +
         0.5 * inertia * (p_.wx[i] * p_.wx[i] + p_.wy[i] * p_.wy[i] + p_.wz[i] * p_.wz[i]);
  }
  return e;
}

double Engine::total_energy() const {
  double e = kinetic_energy() + 0.5 * plate_.mass * (plate_.VX * plate_.VX + plate_.VZ * plate_.VZ);
  e += load_force_ * plate_.Z;
  if (bottom_.loaded) e += 0.5 * bottom_.mass * bottom_.VZ * bottom_.VZ - load_force_ * bottom_.Z;
  if (spring_on_) e += 0.5 * kd_ * (plate_.X - anchor()) * (plate_.X - anchor());
  store_springs();
  const auto& row = list_.row_start();
  const auto& partner = list_.partner();
  const NeighbourList& list = list_;
  for (int i = 0; i < p_.n_grains; ++i)
    for (int k = row[i]; k < row[i + 1]; ++k) {
      const int j = partner[k];
      double dx, dy, dz;
      const double rsq = box_.separation(p_.x.data(), p_.y.data(), p_.z.data(), i, j, dx, dy, dz);
      const double overlap = p_.radius[i] + p_.radius[j] - std::sqrt(rsq);
      if (overlap > 0) e += 0.5 * law_.kn * overlap * overlap;
      const double s2 = list.shear_x()[k] * list.shear_x()[k] + list.shear_y()[k] * list.shear_y()[k] +
                        list.shear_z()[k] * list.shear_z()[k];
      e += 0.5 * law_.kt * s2;
    }
  return e;
}

DynamicState Engine::capture() const {
  DynamicState s;
  const int ng = p_.n_grains;
  s.step = step_;
#define SLIPFORK_CAPTURE_GRAINS(name) s.name.assign(p_.name.begin(), p_.name.begin() + ng);
  SLIPFORK_GRAIN_MOTION(SLIPFORK_CAPTURE_GRAINS)
  SLIPFORK_GRAIN_IMAGES(SLIPFORK_CAPTURE_GRAINS)
#undef SLIPFORK_CAPTURE_GRAINS
#define SLIPFORK_CAPTURE_COPY(name) s.name = name##_;
  SLIPFORK_GRAIN_BUILD(SLIPFORK_CAPTURE_COPY)
  SLIPFORK_TOP_PLATE_DRIVE(SLIPFORK_CAPTURE_COPY)
#undef SLIPFORK_CAPTURE_COPY
#define SLIPFORK_CAPTURE_PLATE(name) s.name = plate_.name;
  SLIPFORK_TOP_PLATE_BODY(SLIPFORK_CAPTURE_PLATE)
#undef SLIPFORK_CAPTURE_PLATE
  if (bottom_.loaded) {
    s.bottom_plate.emplace();
#define SLIPFORK_CAPTURE_BOTTOM(name) s.bottom_plate->name = bottom_.name;
    SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_CAPTURE_BOTTOM)
#undef SLIPFORK_CAPTURE_BOTTOM
    s.bottom_plate->build_Z = build_Zb_;
  }
  store_springs();
  const auto h = list_.history();
#define SLIPFORK_CAPTURE_HISTORY(name) s.name = h.name;
  SLIPFORK_CONTACT_PAIRS(SLIPFORK_CAPTURE_HISTORY)
  SLIPFORK_CONTACT_SPRINGS(SLIPFORK_CAPTURE_HISTORY)
#undef SLIPFORK_CAPTURE_HISTORY
  s.rng = rng_.s;
  return s;
}

void Engine::restore(const DynamicState& s) {
  const int ng = p_.n_grains;
  if (static_cast<int>(s.x.size()) != ng) throw std::runtime_error("snapshot has a different number of grains");
  if (s.bottom_plate.has_value() != bottom_.loaded)
    throw std::runtime_error(bottom_.loaded ? "snapshot has no loaded bottom plate's state (a fixed-bottom trajectory)"
                                            : "snapshot holds a loaded bottom plate, the configuration a fixed one");
  // Rebuild the list exactly as it was built: from the build positions.
  std::copy(s.build_x.begin(), s.build_x.end(), p_.x.begin());
  std::copy(s.build_y.begin(), s.build_y.end(), p_.y.begin());
  std::copy(s.build_z.begin(), s.build_z.end(), p_.z.begin());
  plate_.X = s.build_X;
  plate_.Z = s.build_Z;
  place_top_plate();
  if (bottom_.loaded) {
    bottom_.Z = s.bottom_plate->build_Z;
    place_bottom_plate();
  }
  near_valid_ = false;  // the snapshot's springs replace everything the near pairs held
  springs_stored_ = true;
  list_.build(p_, box_, skin_);
  batch_.prepare(list_, p_, overlap_guard_sq_, near_margin_);
  list_.set_history({s.contact_i, s.contact_j, s.contact_sx, s.contact_sy, s.contact_sz});
#define SLIPFORK_RESTORE_COPY(name) name##_ = s.name;
  SLIPFORK_GRAIN_BUILD(SLIPFORK_RESTORE_COPY)
  SLIPFORK_TOP_PLATE_DRIVE(SLIPFORK_RESTORE_COPY)
#undef SLIPFORK_RESTORE_COPY
  if (bottom_.loaded) build_Zb_ = s.bottom_plate->build_Z;

#define SLIPFORK_RESTORE_GRAINS(name) std::copy(s.name.begin(), s.name.end(), p_.name.begin());
  SLIPFORK_GRAIN_MOTION(SLIPFORK_RESTORE_GRAINS)
  SLIPFORK_GRAIN_IMAGES(SLIPFORK_RESTORE_GRAINS)
#undef SLIPFORK_RESTORE_GRAINS
#define SLIPFORK_RESTORE_PLATE(name) plate_.name = s.name;
  SLIPFORK_TOP_PLATE_BODY(SLIPFORK_RESTORE_PLATE)
#undef SLIPFORK_RESTORE_PLATE
  place_top_plate();
  if (bottom_.loaded) {
#define SLIPFORK_RESTORE_BOTTOM(name) bottom_.name = s.bottom_plate->name;
    SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_RESTORE_BOTTOM)
#undef SLIPFORK_RESTORE_BOTTOM
    place_bottom_plate();
  }
  step_ = s.step;
  spring_on_ = true;
  rng_.s = s.rng;
}

}  // namespace slipfork
