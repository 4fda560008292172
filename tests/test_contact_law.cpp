// The contact law against a hand evaluation of LAMMPS pair gran/hooke/history
// (src/GRANULAR/pair_gran_hooke_history.cpp, compute()), written out here
// independently, statement by statement as LAMMPS has it: 1/r^2 as 1/rsq,
// |shear| and |fs| as square roots, fn/fs and meff*gammat*vtr/kt spelled out.
// The evaluator under test computes 1/r^2 as (1/r)^2 and compares squares;
// the two agree to a few ulps, hence the relative tolerance 1e-12 throughout.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/contact_law.hpp"
#include "scene_helpers.hpp"

namespace {

using scene::Vec3;

struct Hand {
  Vec3 f;        // force on i (j gets -f)
  Vec3 torque_i;  // torque on i
  Vec3 torque_j;  // torque on j
  Vec3 shear;     // history after the evaluation
  Vec3 vtr;       // relative tangential velocity at the contact point
  double fn;      // mu |F_n|
  double fs;      // |F_t| before the cap
  bool capped;
};

// LAMMPS pair gran/hooke/history, one pair, newton on. xi, xj, vi, vj, wi, wj
// are the two spheres' states; del = xi - xj.
Hand lammps_hooke_history(double kn, double kt, double gamman, double gammat, double xmu, double dt,
                          const Vec3& xi, const Vec3& xj, const Vec3& vi, const Vec3& vj,
                          const Vec3& wi, const Vec3& wj, double radi, double radj, double meff,
                          Vec3 shear) {
  const double delx = xi[0] - xj[0], dely = xi[1] - xj[1], delz = xi[2] - xj[2];
  const double rsq = delx * delx + dely * dely + delz * delz;
  const double radsum = radi + radj;
  REQUIRE(rsq < radsum * radsum);  // a contact: the case the formula is for
  const double r = std::sqrt(rsq);
  const double rinv = 1.0 / r;
  const double rsqinv = 1.0 / rsq;

  // relative translational velocity
  const double vr1 = vi[0] - vj[0], vr2 = vi[1] - vj[1], vr3 = vi[2] - vj[2];
  // normal component
  const double vnnr = vr1 * delx + vr2 * dely + vr3 * delz;
  const double vn1 = delx * vnnr * rsqinv, vn2 = dely * vnnr * rsqinv, vn3 = delz * vnnr * rsqinv;
  // tangential component
  const double vt1 = vr1 - vn1, vt2 = vr2 - vn2, vt3 = vr3 - vn3;
  // relative rotational velocity
  const double wr1 = (radi * wi[0] + radj * wj[0]) * rinv;
  const double wr2 = (radi * wi[1] + radj * wj[1]) * rinv;
  const double wr3 = (radi * wi[2] + radj * wj[2]) * rinv;
  // normal forces = Hookian contact + normal velocity damping
  const double damp = meff * gamman * vnnr * rsqinv;
  const double ccel = kn * (radsum - r) * rinv - damp;
  // relative velocities at the contact point
  const double vtr1 = vt1 - (delz * wr2 - dely * wr3);
  const double vtr2 = vt2 - (delx * wr3 - delz * wr1);
  const double vtr3 = vt3 - (dely * wr1 - delx * wr2);
  // shear history effects
  shear[0] += vtr1 * dt;
  shear[1] += vtr2 * dt;
  shear[2] += vtr3 * dt;
  const double shrmag = std::sqrt(shear[0] * shear[0] + shear[1] * shear[1] + shear[2] * shear[2]);
  // rotate shear displacements
  double rsht = shear[0] * delx + shear[1] * dely + shear[2] * delz;
  rsht *= rsqinv;
  shear[0] -= rsht * delx;
  shear[1] -= rsht * dely;
  shear[2] -= rsht * delz;
  // tangential forces = shear + tangential velocity damping
  double fs1 = -(kt * shear[0] + meff * gammat * vtr1);
  double fs2 = -(kt * shear[1] + meff * gammat * vtr2);
  double fs3 = -(kt * shear[2] + meff * gammat * vtr3);
  // rescale frictional displacements and forces if needed
  const double fs = std::sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3);
  const double fn = xmu * std::fabs(ccel * r);
  Hand out;
  out.fn = fn;
  out.fs = fs;
  out.capped = fs > fn;
  if (fs > fn) {
    if (shrmag != 0.0) {
      shear[0] = (fn / fs) * (shear[0] + meff * gammat * vtr1 / kt) - meff * gammat * vtr1 / kt;
      shear[1] = (fn / fs) * (shear[1] + meff * gammat * vtr2 / kt) - meff * gammat * vtr2 / kt;
      shear[2] = (fn / fs) * (shear[2] + meff * gammat * vtr3 / kt) - meff * gammat * vtr3 / kt;
      fs1 *= fn / fs;
      fs2 *= fn / fs;
      fs3 *= fn / fs;
    } else {
      fs1 = fs2 = fs3 = 0.0;
    }
  }
  // forces & torques
  out.f = {delx * ccel + fs1, dely * ccel + fs2, delz * ccel + fs3};
  const double tor1 = rinv * (dely * fs3 - delz * fs2);
  const double tor2 = rinv * (delz * fs1 - delx * fs3);
  const double tor3 = rinv * (delx * fs2 - dely * fs1);
  out.torque_i = {-radi * tor1, -radi * tor2, -radi * tor3};
  out.torque_j = {-radj * tor1, -radj * tor2, -radj * tor3};
  out.shear = shear;
  out.vtr = {vtr1, vtr2, vtr3};
  return out;
}

// |a - b| <= rel * |b| componentwise against the vector's magnitude (a
// component may be near zero where the vector is not).
void require_close(const Vec3& a, const Vec3& b, double rel = 1e-12) {
  const double scale = std::max(scene::norm(b), 1e-300);
  for (int k = 0; k < 3; ++k) {
    INFO("component " << k << ": " << a[k] << " vs " << b[k]);
    CHECK(std::fabs(a[k] - b[k]) <= rel * scale);
  }
}

struct Case {
  const char* name;
  double gamma_t, mu;
  Vec3 xi, xj, vi, vj, wi, wj;
  double radi, radj, meff;
  Vec3 shear;
  bool expect_capped;
};

// Runs the evaluator under test on a case and compares with the hand
// evaluation: force, both torques as the engine applies them (-r t), history.
void compare(const Case& c) {
  INFO(c.name);
  const double kn = 1350.0, kt = 2.0 / 7.0 * kn, gamma_n = 7.4, dt = 5e-3;
  const Hand hand = lammps_hooke_history(kn, kt, gamma_n, c.gamma_t, c.mu, dt, c.xi, c.xj, c.vi, c.vj,
                                         c.wi, c.wj, c.radi, c.radj, c.meff, c.shear);
  REQUIRE(hand.capped == c.expect_capped);  // the case covers the branch it claims

  const slipfork::ContactParams law{kn, kt, gamma_n, c.gamma_t, c.mu};
  const double dx = c.xi[0] - c.xj[0], dy = c.xi[1] - c.xj[1], dz = c.xi[2] - c.xj[2];
  double s0 = c.shear[0], s1 = c.shear[1], s2 = c.shear[2];
  const auto got = slipfork::evaluate_contact(
      law, dt, dx, dy, dz, dx * dx + dy * dy + dz * dz, c.radi, c.radj, c.meff, c.vi[0] - c.vj[0],
      c.vi[1] - c.vj[1], c.vi[2] - c.vj[2], c.wi[0], c.wi[1], c.wi[2], c.wj[0], c.wj[1], c.wj[2], s0, s1, s2);

  require_close({got.fx, got.fy, got.fz}, hand.f);
  require_close({-c.radi * got.tx, -c.radi * got.ty, -c.radi * got.tz}, hand.torque_i);
  require_close({-c.radj * got.tx, -c.radj * got.ty, -c.radj * got.tz}, hand.torque_j);
  require_close({s0, s1, s2}, hand.shear);

  // Physics the formula implies, checked on the result itself.
  const Vec3 del{dx, dy, dz};
  const double r = scene::norm(del);
  const Vec3 n{dx / r, dy / r, dz / r};
  const Vec3 f{got.fx, got.fy, got.fz};
  const double f_n = scene::dot(f, n);
  const Vec3 f_t{f[0] - f_n * n[0], f[1] - f_n * n[1], f[2] - f_n * n[2]};
  // the history spring lies in the tangent plane after the rotation
  CHECK(std::fabs(scene::dot({s0, s1, s2}, n)) <= 1e-12 * scene::norm({s0, s1, s2}));
  // the tangential force is the spring plus damping, -(kt xi + meff gamma_t
  // v_t), with the spring as left after the call (rescaled when capped)
  const Vec3 spring_force{-(kt * s0 + c.meff * c.gamma_t * hand.vtr[0]), -(kt * s1 + c.meff * c.gamma_t * hand.vtr[1]),
                          -(kt * s2 + c.meff * c.gamma_t * hand.vtr[2])};
  require_close(f_t, spring_force, 1e-11);  // f_t from a projection: a few more roundings
  if (c.expect_capped) {
    // sliding: |F_t| = mu |F_n|
    CHECK(scene::norm(f_t) == Approx(c.mu * std::fabs(f_n)).epsilon(1e-12));
  } else {
    CHECK(scene::norm(f_t) < c.mu * std::fabs(f_n));
  }
}

}  // namespace

TEST_CASE("contact law equals a hand evaluation of LAMMPS gran/hooke/history", "[physics][contact]") {
  // Oblique geometry with spins on both spheres, so the rotational part of the
  // contact-point velocity and the tilt of an old history spring out of the
  // tangent plane both enter.
  const Vec3 xi{1.30, 2.05, 3.10}, xj{0.62, 1.71, 2.62};  // r ~ 0.90 < 1: overlap ~0.1 d
  const Vec3 vi{0.30, -0.20, 0.15}, vj{-0.10, 0.25, -0.05};
  const Vec3 wi{0.7, -1.1, 0.4}, wj{-0.3, 0.5, 1.2};
  const double radi = 0.5, radj = 0.47, meff = 1.0 * 0.83 / 1.83;

  SECTION("sticking, gamma_t = 0, old spring partly out of the tangent plane") {
    compare({"stick", 0.0, 0.5, xi, xj, vi, vj, wi, wj, radi, radj, meff, {1e-3, -2e-3, 1.5e-3}, false});
  }
  SECTION("sticking, gamma_t > 0") {
    compare({"stick damped", 15.0, 0.5, xi, xj, vi, vj, wi, wj, radi, radj, meff, {1e-3, -2e-3, 1.5e-3}, false});
  }
  SECTION("sliding (capped), gamma_t = 0") {
    compare({"slide", 0.0, 0.5, xi, xj, vi, vj, wi, wj, radi, radj, meff, {0.2, -0.3, 0.15}, true});
  }
  SECTION("sliding (capped), gamma_t > 0: the history keeps the damping part out of the rescale") {
    compare({"slide damped", 15.0, 0.3, xi, xj, vi, vj, wi, wj, radi, radj, meff, {0.2, -0.3, 0.15}, true});
  }
  SECTION("fixed partner (meff = m_i), unequal radii, zero history") {
    compare({"fixed", 15.0, 0.5, {2.0, 2.0, 0.95}, {2.1, 1.95, 0.0}, vi, {0, 0, 0}, wi, {0, 0, 0}, 0.5, 0.5, 1.0,
             {0, 0, 0}, false});
  }
}

TEST_CASE("engine applies the contact law to grain-grain and grain-plate pairs", "[physics][contact]") {
  // One grain touching another grain, a fixed bottom-plate sphere and a
  // top-plate sphere; after reset_forces() (fresh history) the force and torque
  // on every body must be the sum of hand-evaluated pair terms with the
  // effective masses of SPEC: m_i m_j/(m_i+m_j), m_i for the fixed plate,
  // m_i M/(m_i+M) for the top plate of mass M, whose spheres move with the
  // plate velocity (VX, 0, VZ) and do not spin.
  const double lx = 6.0, ly = 6.0;
  slipfork::Config cfg = scene::small_config(lx, ly);
  cfg.contact.gamma_t = 12.0;
  scene::Spheres s;
  s.radius = {0.5, 0.45};
  s.mass = {1.0, 0.729};
  s.bottom_x = {3.05};
  s.bottom_y = {2.98};
  s.bottom_z = {0.0};
  s.top_x = {2.92};
  s.top_y = {3.03};
  s.top_mass = 7.0;
  slipfork::Engine engine(cfg, scene::geometry(s));
  auto& p = engine.mutable_particles();
  const Vec3 x0{3.0, 3.0, 0.97}, x1{3.65, 3.3, 1.52};
  const Vec3 v0{0.2, -0.1, 0.05}, v1{-0.3, 0.1, 0.2}, w0{0.5, 0.8, -0.6}, w1{-1.0, 0.3, 0.2};
  scene::set_grain(p, 0, x0, v0, w0);
  scene::set_grain(p, 1, x1, v1, w1);
  auto& plate = engine.mutable_plate();
  plate.X = 0.0;
  plate.Z = 1.95;
  plate.VX = 0.07;
  plate.VZ = -0.04;
  engine.reset_forces();

  const double kn = cfg.contact.kn, kt = cfg.kt_resolved(), gn = cfg.contact.gamma_n,
               gt = cfg.contact.gamma_t, mu = cfg.contact.mu, dt = cfg.run.dt;
  const Vec3 zero{0, 0, 0};
  const Vec3 xb{3.05, 2.98, 0.0}, xt{2.92, 3.03, 1.95}, vt{0.07, 0.0, -0.04};
  const double m0 = 1.0, m1 = 0.729, M = 7.0;
  const Hand h01 = lammps_hooke_history(kn, kt, gn, gt, mu, dt, x0, x1, v0, v1, w0, w1, 0.5, 0.45,
                                        m0 * m1 / (m0 + m1), zero);
  const Hand h0b = lammps_hooke_history(kn, kt, gn, gt, mu, dt, x0, xb, v0, zero, w0, zero, 0.5, 0.5, m0, zero);
  const Hand h0t = lammps_hooke_history(kn, kt, gn, gt, mu, dt, x0, xt, v0, vt, w0, zero, 0.5, 0.5,
                                        m0 * M / (m0 + M), zero);
  const Hand h1t = lammps_hooke_history(kn, kt, gn, gt, mu, dt, x1, xt, v1, vt, w1, zero, 0.45, 0.5,
                                        m1 * M / (m1 + M), zero);
  auto sum = [](std::initializer_list<Vec3> vs) {
    Vec3 out{0, 0, 0};
    for (const auto& v : vs)
      for (int k = 0; k < 3; ++k) out[k] += v[k];
    return out;
  };
  auto neg = [](const Vec3& v) { return Vec3{-v[0], -v[1], -v[2]}; };
  require_close(scene::force(p, 0), sum({h01.f, h0b.f, h0t.f}));
  require_close(scene::force(p, 1), sum({neg(h01.f), h1t.f}));
  require_close(scene::torque(p, 0), sum({h01.torque_i, h0b.torque_i, h0t.torque_i}));
  require_close(scene::torque(p, 1), sum({h01.torque_j, h1t.torque_i}));
  // the top plate carries minus the grains' forces from its sphere (no load, no spring)
  const Vec3 on_plate = neg(sum({h0t.f, h1t.f}));
  CHECK(engine.plate().FX == Approx(on_plate[0]).epsilon(1e-12));
  CHECK(engine.plate().FZ == Approx(on_plate[2]).epsilon(1e-12));
}
