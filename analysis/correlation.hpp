// Velocity autocorrelation of a relaxation replica, accumulated on the fly:
// C(t, t + s) = sum_i v_i(t).v_i(t + s) / sum_i v_i(t).v_i(t).
#pragma once
#include <vector>

namespace slipfork {

class VelocityCorrelation {
 public:
  // The velocities at the fork time t (the origin of every lag).
  void set_origin(const double* vx, const double* vy, const double* vz, int n);
  // Adds the point s = lag: the correlation of the current velocities with the origin's.
  void add(double lag, const double* vx, const double* vy, const double* vz);

  const std::vector<double>& lags() const { return lags_; }
  const std::vector<double>& values() const { return values_; }  // normalised: C(t, t) = 1
  double normalisation() const { return norm_; }

 private:
  std::vector<double> ox_, oy_, oz_;
  double norm_ = 0;
  std::vector<double> lags_, values_;
};

}  // namespace slipfork
