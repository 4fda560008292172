#include "analysis/correlation.hpp"

namespace slipfork {

void VelocityCorrelation::set_origin(const double* vx, const double* vy, const double* vz, int n) {
  ox_.assign(vx, vx + n);
  oy_.assign(vy, vy + n);
  oz_.assign(vz, vz + n);
  norm_ = 0;
  for (int i = 0; i < n; ++i) norm_ += vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i];
  lags_.clear();
  values_.clear();
}

void VelocityCorrelation::add(double lag, const double* vx, const double* vy, const double* vz) {
  double dot = 0;
  for (std::size_t i = 0; i < ox_.size(); ++i) dot += ox_[i] * vx[i] + oy_[i] * vy[i] + oz_[i] * vz[i];
  lags_.push_back(lag);
  values_.push_back(norm_ > 0 ? dot / norm_ : 0.0);
}

}  // namespace slipfork
