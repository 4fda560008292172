// The contacts of one step laid out contiguously, so the contact law runs as
// one loop the compiler vectorises (gather, evaluate, scatter).
#pragma once
#include <cstdint>
#include <vector>

#include "engine/contact_law.hpp"
#include "engine/state.hpp"

namespace slipfork {

struct ContactBatch {
  // inputs, one entry per touching pair, in neighbour-list order
  std::vector<std::int32_t> i, j, k;  // grain, partner, list slot
  std::vector<double> dx, dy, dz, rsq;  // x_i - x_j at the nearest image
  // outputs: the updated history springs, force on i and torque vector
  std::vector<double> sx, sy, sz, fx, fy, fz, tx, ty, tz;

  void reserve(std::size_t n);  // sized at rebuilds, never per step
  std::size_t capacity() const { return i.size(); }
};

// The contact law on entries [0, n). Compiled for AVX2 and for baseline
// x86-64, chosen at run time: both give the same bits (IEEE operations lane
// by lane, no FMA), so results do not depend on the host.
// Particle data is read through the pair indices; springs through the list slot.
void evaluate_contacts(const ContactParams& law, double dt, std::size_t n, ContactBatch& b, const Particles& p,
                       const double* shear_x, const double* shear_y, const double* shear_z);

}  // namespace slipfork
