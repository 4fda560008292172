#include "replica/perturbation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "engine/config.hpp"

namespace slipfork {

std::string kind_name(PulseKind kind) {
  switch (kind) {
    case PulseKind::PressurePlus: return "P+";
    case PulseKind::PressureMinus: return "P-";
    case PulseKind::ShearPlus: return "sigma+";
    case PulseKind::ShearMinus: return "sigma-";
  }
  return "?";
}

std::string shape_name(PulseShape shape) {
  switch (shape) {
    case PulseShape::Train: return "train";
    case PulseShape::Single: return "single";
    case PulseShape::Sine: return "sine";
  }
  return "?";
}

std::string plates_name(PulsePlates plates) { return plates == PulsePlates::Both ? "both" : "top"; }

bool is_pressure(PulseKind kind) { return kind == PulseKind::PressurePlus || kind == PulseKind::PressureMinus; }

double kind_sign(PulseKind kind) {
  return kind == PulseKind::PressurePlus || kind == PulseKind::ShearPlus ? 1.0 : -1.0;
}

double omega_of_pulses(double pulses, double tau) { return 2.0 * std::numbers::pi * pulses / tau; }

double waveform(PulseShape shape, double omega, double s) {
  switch (shape) {
    case PulseShape::Train: return 0.5 * (1.0 - std::sin(0.5 * std::numbers::pi + omega * s));
    case PulseShape::Single:
      return omega * s < 2.0 * std::numbers::pi ? 0.5 * (1.0 - std::sin(0.5 * std::numbers::pi + omega * s)) : 0.0;
    case PulseShape::Sine: return std::sin(omega * s);
  }
  return 0.0;
}

void pulse_force(const Perturbation& p, double s, double p0, double sigma_fork, double area, double& fx, double& fz) {
  const double load = kind_sign(p.kind) * p.alpha * waveform(p.shape, p.omega, s);
  if (is_pressure(p.kind)) fz -= load * p0 * area;
  else fx += load * sigma_fork * area;
}

double lowest_normal_load(const Perturbation& p) {
  const bool lowers = p.kind == PulseKind::PressureMinus || (p.kind == PulseKind::PressurePlus && p.shape == PulseShape::Sine);
  return lowers ? 1.0 - p.alpha : 1.0;
}

void check_amplitude(const Perturbation& p, const std::string& what) {
  if (lowest_normal_load(p) > 0) return;
  char message[256];
  std::snprintf(message, sizeof message,
                "%s = %g with %s %s turns the normal load to %g P0 (it must stay > 0: expected alpha < 1)", what.c_str(), p.alpha,
                kind_name(p.kind).c_str(), shape_name(p.shape).c_str(), lowest_normal_load(p));
  throw InputError(message);
}

std::int64_t step_divisor(double omega, double dt) {
  const double needed = 20.0 * dt * omega / (2.0 * std::numbers::pi);
  // the relative 1e-12 keeps a period of exactly 20 dt / k from rounding up to k + 1
  return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(needed * (1 - 1e-12))));
}

}  // namespace slipfork
