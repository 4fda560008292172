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

// The law in two parts, so that a caller can skip the cap's square root and
// division when no contact of a batch slides (evaluate_contact is both).
// The trial: everything up to the Coulomb test, history spring advanced and
// rotated into the tangent plane.
struct TrialContact {
  double r, rinv, ccel, vtr1, vtr2, vtr3, fs1, fs2, fs3, fs_sq, fn, shrmag2, damp_t;
};

// del = x_i - x_j (minimum image), vr = v_i - v_j, w = angular velocities.
// history (in/out) is the Cundall-Strack spring xi of the pair; the caller
// has already checked r < r_i + r_j. Follows LAMMPS step by step; it only
// avoids work that cannot change the result's meaning (1/r^2 as (1/r)^2,
// magnitudes compared squared, the sqrt taken only when a force is capped),
// so it agrees with LAMMPS to rounding.
inline TrialContact trial_contact(const ContactParams& p, double dt, double delx, double dely, double delz, double rsq,
                                  double radi, double radj, double meff, double vr1, double vr2, double vr3, double wi1,
                                  double wi2, double wi3, double wj1, double wj2, double wj3, double& shear0,
                                  double& shear1, double& shear2) {
  TrialContact t;
  t.r = std::sqrt(rsq);
  const double r = t.r;
  const double rinv = 1.0 / r;
  t.rinv = rinv;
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
  t.ccel = p.kn * (radsum - r) * rinv - damp;

  // tangential relative velocity at the contact point
  t.vtr1 = vt1 - (delz * wr2 - dely * wr3);
  t.vtr2 = vt2 - (delx * wr3 - delz * wr1);
  t.vtr3 = vt3 - (dely * wr1 - delx * wr2);

  // history: increment, then rotate back into the tangent plane
  shear0 += t.vtr1 * dt;
  shear1 += t.vtr2 * dt;
  shear2 += t.vtr3 * dt;
  t.shrmag2 = shear0 * shear0 + shear1 * shear1 + shear2 * shear2;
  const double rsht = (shear0 * delx + shear1 * dely + shear2 * delz) * rsqinv;
  shear0 -= rsht * delx;
  shear1 -= rsht * dely;
  shear2 -= rsht * delz;

  // tangential force: spring and damping, to be capped at mu |F_n|
  t.damp_t = meff * p.gamma_t;
  t.fs1 = -(p.kt * shear0 + t.damp_t * t.vtr1);
  t.fs2 = -(p.kt * shear1 + t.damp_t * t.vtr2);
  t.fs3 = -(p.kt * shear2 + t.damp_t * t.vtr3);
  t.fs_sq = t.fs1 * t.fs1 + t.fs2 * t.fs2 + t.fs3 * t.fs3;
  t.fn = p.mu * std::fabs(t.ccel * r);
  return t;
}

// Whether the trial force exceeds the Coulomb limit.
inline bool slides(const TrialContact& t) { return t.fs_sq > t.fn * t.fn; }
// The factor that brings a sliding force back to the limit.
inline double cap_ratio(const TrialContact& t) { return t.fn / std::sqrt(t.fs_sq); }

// The cap and the outputs. `ratio` must be cap_ratio(t) when slides(t); it
// is not read otherwise.
inline ContactResult capped_contact(const ContactParams& p, const TrialContact& t, double delx, double dely,
                                    double delz, double ratio, double& shear0, double& shear1, double& shear2) {
  // Written with selects, not branches, so a loop over contacts vectorises;
  // each select keeps exactly the value the branchy LAMMPS code would.
  const bool capped = slides(t);
  const bool has_spring = t.shrmag2 != 0.0;
  const double c = t.damp_t / p.kt;
  const bool rescale = capped & has_spring;
  const double scale = has_spring ? ratio : 0.0;  // a capped force without a spring vanishes
  shear0 = rescale ? ratio * (shear0 + c * t.vtr1) - c * t.vtr1 : shear0;
  shear1 = rescale ? ratio * (shear1 + c * t.vtr2) - c * t.vtr2 : shear1;
  shear2 = rescale ? ratio * (shear2 + c * t.vtr3) - c * t.vtr3 : shear2;
  const double fs1 = capped ? t.fs1 * scale : t.fs1;
  const double fs2 = capped ? t.fs2 * scale : t.fs2;
  const double fs3 = capped ? t.fs3 * scale : t.fs3;

  ContactResult out;
  out.fx = delx * t.ccel + fs1;
  out.fy = dely * t.ccel + fs2;
  out.fz = delz * t.ccel + fs3;
  out.tx = t.rinv * (dely * fs3 - delz * fs2);
  out.ty = t.rinv * (delz * fs1 - delx * fs3);
  out.tz = t.rinv * (delx * fs2 - dely * fs1);
  return out;
}

inline ContactResult evaluate_contact(const ContactParams& p, double dt, double delx, double dely, double delz,
                                      double rsq, double radi, double radj, double meff, double vr1, double vr2,
                                      double vr3, double wi1, double wi2, double wi3, double wj1, double wj2,
                                      double wj3, double& shear0, double& shear1, double& shear2) {
  const TrialContact t = trial_contact(p, dt, delx, dely, delz, rsq, radi, radj, meff, vr1, vr2, vr3, wi1, wi2, wi3,
                                       wj1, wj2, wj3, shear0, shear1, shear2);
  return capped_contact(p, t, delx, dely, delz, cap_ratio(t), shear0, shear1, shear2);
}

}  // namespace slipfork
