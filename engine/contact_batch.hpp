// The contacts of one step laid out contiguously, so the contact law runs as
// one loop the compiler vectorises (gather, evaluate, scatter).
#pragma once
#include <cstdint>
#include <vector>

#include "engine/contact_law.hpp"

namespace slipfork {

struct ContactBatch {
  // inputs, one entry per touching pair, in neighbour-list order
  std::vector<std::int32_t> i, j, k;  // grain, partner, list slot
  std::vector<double> dx, dy, dz, rsq, ri, rj, meff;
  std::vector<double> vrx, vry, vrz, wix, wiy, wiz, wjx, wjy, wjz;
  std::vector<double> sx, sy, sz;  // history springs, updated in place
  // outputs
  std::vector<double> fx, fy, fz, tx, ty, tz;

  void reserve(std::size_t n);  // sized at rebuilds, never per step
  std::size_t capacity() const { return i.size(); }
};

// The contact law on entries [0, n). Compiled for AVX2 and for baseline
// x86-64, chosen at run time: both give the same bits (IEEE operations lane
// by lane, no FMA), so results do not depend on the host.
void evaluate_contacts(const ContactParams& law, double dt, std::size_t n, ContactBatch& b);

}  // namespace slipfork
