#include "analysis/resonance.hpp"

#include "analysis/splitmix.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace slipfork {

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();
constexpr int bootstrap_resamples = 400;
constexpr std::uint64_t bootstrap_seed = 0x736c6970666f726bULL;  // "slipfork"

void validate(const std::vector<double>& omegas, const std::vector<std::vector<double>>& responses) {
  for (std::size_t w = 0; w < omegas.size(); ++w) {
    if (!(omegas[w] > 0) || !std::isfinite(omegas[w]))
      throw std::invalid_argument("resonance: frequency " + std::to_string(w) + " is not positive and finite");
    if (w > 0 && !(omegas[w] > omegas[w - 1]))
      throw std::invalid_argument("resonance: frequencies are not strictly ascending at " + std::to_string(w));
  }
  for (std::size_t f = 0; f < responses.size(); ++f)
    if (responses[f].size() != omegas.size())
      throw std::invalid_argument("resonance: fork " + std::to_string(f) + " has " +
                                  std::to_string(responses[f].size()) + " responses for " +
                                  std::to_string(omegas.size()) + " frequencies");
}

// Mean over the given rows (in their order) of the finite values at each omega; NaN where none.
std::vector<double> mean_curve(std::size_t n_omega, const std::vector<std::vector<double>>& responses,
                               const std::vector<std::size_t>& rows) {
  std::vector<double> sum(n_omega, 0.0), mean(n_omega, nan);
  std::vector<int> count(n_omega, 0);
  for (std::size_t f : rows)
    for (std::size_t w = 0; w < n_omega; ++w)
      if (std::isfinite(responses[f][w])) sum[w] += responses[f][w], ++count[w];
  for (std::size_t w = 0; w < n_omega; ++w)
    if (count[w] > 0) mean[w] = sum[w] / count[w];
  return mean;
}

double median(std::vector<double> v) {
  if (v.empty()) return nan;
  std::sort(v.begin(), v.end());
  const std::size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

struct PeakEstimate {
  std::optional<double> omega_tr;
  double peak_omega = nan, peak_response = nan, background = nan;
  double neighbour_half_width = nan;  // half of omega_{p+1} - omega_{p-1}, when both exist
  std::string note;
};

PeakEstimate estimate_peak(const std::vector<double>& omegas, const std::vector<double>& mean) {
  PeakEstimate e;
  std::vector<std::size_t> pts;  // grid points where the mean curve exists
  for (std::size_t w = 0; w < mean.size(); ++w)
    if (std::isfinite(mean[w])) pts.push_back(w);
  if (pts.empty()) {
    e.note = "no responses";
    return e;
  }
  std::size_t p = 0;  // position in pts of the first maximum
  for (std::size_t i = 1; i < pts.size(); ++i)
    if (mean[pts[i]] > mean[pts[p]]) p = i;
  e.peak_omega = omegas[pts[p]];
  e.peak_response = mean[pts[p]];
  std::vector<double> rest;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (i + 1 < p || i > p + 1) rest.push_back(std::abs(mean[pts[i]]));
  e.background = median(rest);

  if (pts.size() < 3) {
    e.note = "too few frequencies";
    return e;
  }
  if (p == 0 || p + 1 == pts.size()) {
    e.note = "peak at the edge of the grid";
    return e;
  }
  const std::size_t lo = pts[p - 1], mid = pts[p], hi = pts[p + 1];
  e.neighbour_half_width = 0.5 * (omegas[hi] - omegas[lo]);
  const double u0 = std::log(omegas[lo]), u1 = std::log(omegas[mid]), u2 = std::log(omegas[hi]);
  const double y0 = mean[lo], y1 = mean[mid], y2 = mean[hi];
  // Vertex of the parabola through the three points. y1 is the first maximum, so y0 < y1 >= y2
  // and both terms of den are >= 0, the first > 0: the parabola opens downwards.
  const double den = (u1 - u0) * (y1 - y2) - (u1 - u2) * (y1 - y0);
  const double num = (u1 - u0) * (u1 - u0) * (y1 - y2) - (u1 - u2) * (u1 - u2) * (y1 - y0);
  const double u_vertex = den > 0 ? u1 - 0.5 * num / den : u1;
  e.omega_tr = std::exp(std::clamp(u_vertex, u0, u2));
  return e;
}

}  // namespace

ResonanceCurve average_over_forks(const std::vector<double>& omegas,
                                  const std::vector<std::vector<double>>& responses) {
  validate(omegas, responses);
  const std::size_t n = omegas.size();
  ResonanceCurve c{omegas, std::vector<double>(n, nan), std::vector<double>(n, nan), std::vector<int>(n, 0)};
  for (std::size_t w = 0; w < n; ++w) {
    double sum = 0;
    int count = 0;
    for (const auto& row : responses)
      if (std::isfinite(row[w])) sum += row[w], ++count;
    c.forks[w] = count;
    if (count == 0) continue;
    const double mean = sum / count;
    c.mean[w] = mean;
    if (count < 2) continue;
    double sq = 0;  // two passes: no cancellation from sum of squares minus square of sum
    for (const auto& row : responses)
      if (std::isfinite(row[w])) sq += (row[w] - mean) * (row[w] - mean);
    c.sem[w] = std::sqrt(sq / (count - 1) / count);
  }
  return c;
}

Resonance estimate_resonance(const std::vector<double>& omegas, const std::vector<std::vector<double>>& responses) {
  validate(omegas, responses);
  std::vector<std::size_t> usable;  // forks with at least one finite response
  for (std::size_t f = 0; f < responses.size(); ++f)
    if (std::any_of(responses[f].begin(), responses[f].end(), [](double r) { return std::isfinite(r); }))
      usable.push_back(f);

  const PeakEstimate full = estimate_peak(omegas, mean_curve(omegas.size(), responses, usable));
  Resonance r;
  r.peak_omega_grid = full.peak_omega;
  r.peak_response = full.peak_response;
  r.peak_to_background = full.peak_response / full.background;  // NaN when the background is
  r.note = full.note;
  if (!full.omega_tr) return r;
  r.omega_tr = full.omega_tr;

  if (usable.size() < 3) {  // too few forks for a bootstrap to mean anything: the grid's resolution
    r.omega_tr_err = full.neighbour_half_width;
    return r;
  }
  SplitMix64 rng(bootstrap_seed);
  std::vector<std::size_t> rows(usable.size());
  // Welford's running mean and variance: identical resamples give exactly 0.
  double mean = 0, m2 = 0;
  for (int b = 1; b <= bootstrap_resamples; ++b) {
    for (auto& row : rows) row = usable[rng.below(usable.size())];
    const PeakEstimate e = estimate_peak(omegas, mean_curve(omegas.size(), responses, rows));
    const double x = e.omega_tr ? *e.omega_tr : e.peak_omega;
    const double delta = x - mean;
    mean += delta / b;
    m2 += delta * (x - mean);
  }
  r.omega_tr_err = std::sqrt(m2 / (bootstrap_resamples - 1));
  return r;
}

std::vector<double> refinement_frequencies(const std::vector<double>& omegas,
                                           const std::vector<std::vector<double>>& responses, double tol) {
  validate(omegas, responses);
  std::vector<std::size_t> all(responses.size());
  for (std::size_t f = 0; f < all.size(); ++f) all[f] = f;
  const std::vector<double> mean = mean_curve(omegas.size(), responses, all);
  const PeakEstimate e = estimate_peak(omegas, mean);
  if (!e.omega_tr) return {};
  // the neighbouring frequencies (of those with a mean) that omega_tr lies between
  double a = 0, b = 0;
  bool found = false;
  for (std::size_t w = 0, previous = omegas.size(); w < omegas.size(); ++w) {
    if (!std::isfinite(mean[w])) continue;
    if (previous < omegas.size() && omegas[previous] <= *e.omega_tr && *e.omega_tr <= omegas[w]) {
      a = omegas[previous];
      b = omegas[w];
      found = true;
      break;
    }
    previous = w;
  }
  if (!found || b - a < tol * *e.omega_tr) return {};
  const double middle = std::sqrt(a * b);
  if (!(middle > a && middle < b)) return {};
  return {middle};
}

}  // namespace slipfork
