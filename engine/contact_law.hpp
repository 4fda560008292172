// The contact law of LAMMPS pair gran/hooke/history (Silbert et al. 2001) as
// one pure evaluator: geometry, relative velocity and the pair's history
// spring in; force and torques out. It knows nothing of lists or files.
#pragma once
#include <cmath>

namespace slipfork {

struct ContactParams {
  double kn, kt, gamma_n, gamma_t, mu;
};

struct ContactResult {
  double fx, fy, fz;     // force on i (j gets the opposite)
  double tx, ty, tz;     // torque vector t: torque on i is -r_i t, on j is -r_j t
};

// del = x_i - x_j (minimum image), vr = v_i - v_j, w = angular velocities.
// history (in/out) is the Cundall-Strack spring xi of the pair; the caller
// has already checked r < r_i + r_j. Follows LAMMPS step by step; it only
// avoids work that cannot change the result's meaning (1/r^2 as (1/r)^2,
// magnitudes compared squared, the sqrt taken only when a force is capped),
// so it agrees with LAMMPS to rounding.
inline ContactResult evaluate_contact(const ContactParams& p, double dt, double delx, double dely,
                                      double delz, double rsq, double radi, double radj,
                                      double meff, double vr1, double vr2, double vr3, double wi1,
                                      double wi2, double wi3, double wj1, double wj2, double wj3,
                                      double& shear0, double& shear1, double& shear2) {
  const double r = std::sqrt(rsq);
  const double rinv = 1.0 / r;
  const double rsqinv = rinv * rinv;
  const double radsum = radi + radj;

  // normal and tangential parts of the relative velocity
  const double vnnr = vr1 * delx + vr2 * dely + vr3 * delz;
  const double vn1 = delx * vnnr * rsqinv;
  const double vn2 = dely * vnnr * rsqinv;
  const double vn3 = delz * vnnr * rsqinv;
  const double vt1 = vr1 - vn1;
  const double vt2 = vr2 - vn2;
  const double vt3 = vr3 - vn3;

  // relative rotational velocity
  const double wr1 = (radi * wi1 + radj * wj1) * rinv;
  const double wr2 = (radi * wi2 + radj * wj2) * rinv;
  const double wr3 = (radi * wi3 + radj * wj3) * rinv;

  // normal force: Hookean spring and velocity damping
  const double damp = meff * p.gamma_n * vnnr * rsqinv;
  const double ccel = p.kn * (radsum - r) * rinv - damp;

  // tangential relative velocity at the contact point
  const double vtr1 = vt1 - (delz * wr2 - dely * wr3);
  const double vtr2 = vt2 - (delx * wr3 - delz * wr1);
  const double vtr3 = vt3 - (dely * wr1 - delx * wr2);

  // history: increment, then rotate back into the tangent plane
  shear0 += vtr1 * dt;
  shear1 += vtr2 * dt;
  shear2 += vtr3 * dt;
  const double shrmag2 = shear0 * shear0 + shear1 * shear1 + shear2 * shear2;
  const double rsht = (shear0 * delx + shear1 * dely + shear2 * delz) * rsqinv;
  shear0 -= rsht * delx;
  shear1 -= rsht * dely;
  shear2 -= rsht * delz;

  // tangential force: spring and damping, capped at mu |F_n| with the spring rescaled
  const double damp_t = meff * p.gamma_t;
  double fs1 = -(p.kt * shear0 + damp_t * vtr1);
  double fs2 = -(p.kt * shear1 + damp_t * vtr2);
  double fs3 = -(p.kt * shear2 + damp_t * vtr3);
  const double fs_sq = fs1 * fs1 + fs2 * fs2 + fs3 * fs3;
  const double fn = p.mu * std::fabs(ccel * r);
  // Written with selects, not branches, so a loop over contacts vectorises;
  // each select keeps exactly the value the branchy LAMMPS code would.
  const bool capped = fs_sq > fn * fn;
  const bool has_spring = shrmag2 != 0.0;
  const double ratio = fn / std::sqrt(fs_sq);
  const double c = damp_t / p.kt;
  const bool rescale = capped & has_spring;
  const double scale = has_spring ? ratio : 0.0;  // a capped force without a spring vanishes
  shear0 = rescale ? ratio * (shear0 + c * vtr1) - c * vtr1 : shear0;
  shear1 = rescale ? ratio * (shear1 + c * vtr2) - c * vtr2 : shear1;
  shear2 = rescale ? ratio * (shear2 + c * vtr3) - c * vtr3 : shear2;
  fs1 = capped ? fs1 * scale : fs1;
  fs2 = capped ? fs2 * scale : fs2;
  fs3 = capped ? fs3 * scale : fs3;

  ContactResult out;
  out.fx = delx * ccel + fs1;
  out.fy = dely * ccel + fs2;
  out.fz = delz * ccel + fs3;
  out.tx = rinv * (dely * fs3 - delz * fs2);
  out.ty = rinv * (delz * fs1 - delx * fs3);
  out.tz = rinv * (delx * fs2 - dely * fs1);
  return out;
}

}  // namespace slipfork
