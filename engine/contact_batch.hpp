// The contacts of one step laid out contiguously, so the contact law runs as
// one loop the compiler vectorises (gather, evaluate, scatter).
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/cache_line.hpp"

#include "engine/contact_law.hpp"
#include "engine/neighbours.hpp"
#include "engine/state.hpp"

namespace slipfork {

// Pairs as the selection reads them: entry s is the pair (own[s], partner[s]),
// in list order, with its constants and its history spring.
struct PairTable {
  std::size_t n = 0;
  const std::int32_t* own = nullptr;
  const std::int32_t* partner = nullptr;
  const double* reach_sq = nullptr;  // (r_i + r_j)^2: touching when rsq < this
  const double* guard_sq = nullptr;  // guard_sq (r_i + r_j) (r_i + r_j)
  const double* meff = nullptr;      // 1 / (1/m_i + 1/m_j)
  double *sx = nullptr, *sy = nullptr, *sz = nullptr;
};

struct ContactBatch {
  // per list slot, fixed between builds (radii and masses never change):
  std::vector<std::int32_t> slot_i;       // the row (grain) of the slot
  std::vector<double> slot_reach_sq;      // (r_i + r_j)^2: touching when rsq < this
  std::vector<double> slot_guard_sq;      // guard_sq (r_i + r_j) (r_i + r_j)
  std::vector<double> slot_meff;          // 1 / (1/m_i + 1/m_j)
  std::vector<double> slot_near_sq;       // (r_i + r_j + near margin)^2
  double guard_sq = 0;                    // (1 - guard.max_overlap)^2

  // The near pairs: the listed pairs closer than r_i + r_j + near margin at
  // their last refresh, in list order, with their springs (which are the
  // pairs' own while the near pairs are current: the list's copy is stale
  // until store_near_springs). Every other listed pair is open and has a zero
  // spring; while no body has moved more than half the margin since the
  // refresh, none of them can touch, so selecting among the near pairs finds
  // exactly the touching pairs of the whole list, in the same order.
  std::vector<std::int32_t> near_slot, near_i, near_j;
  std::vector<double> near_reach_sq, near_guard_sq, near_meff, near_sx, near_sy, near_sz;
  std::size_t near_n = 0;
  // inputs, one entry per touching pair, in neighbour-list order
  std::vector<std::int32_t> i, j, k;  // grain, partner, list slot
  std::vector<double> dx, dy, dz, rsq, meff;  // x_i - x_j at the nearest image
  // history springs: in (gathered from the list), out (updated)
  std::vector<double> sx, sy, sz;
  // outputs, eight doubles per contact: what the contact adds to i's row sum,
  // (f, -r_i t, 0, 0), and what it subtracts from j's, (f, r_j t, 0, 0), where
  // f is the force on i and t the torque vector (torque on i is -r_i t, on j
  // -r_j t); adding -r_i t is subtracting r_i t, bit for bit
  CacheLineVector<double> fi8, fj8;
  // per particle accumulator, eight doubles each: (force, torque, 0, 0);
  // zero between evaluations; a row per cache line
  CacheLineVector<double> force8;
  CacheLineVector<double> pos4;  // scratch of the AVX-512 selection: positions as rows (x, y, z, 0)

  // Sizes the buffers and fills the slot tables after a list build.
  void prepare(const NeighbourList& list, const Particles& p, double guard_sq, double near_margin);
  std::size_t capacity() const { return i.size(); }

  // Takes the near pairs from the list at the current positions, their
  // springs from the list (which must be current); the springs of the pairs
  // left out are zeroed in the list (they are open now).
  void refresh_near(NeighbourList& list, PeriodicBox box, const Particles& p);
  // Writes the near pairs' springs back to their list slots.
  void store_near_springs(NeighbourList& list) const;
  PairTable near_table();
};

// Finds the touching pairs of the table at the current positions, in table
// order, into b's inputs (the springs gathered too, b.k the table entry);
// open pairs' springs are zeroed in the table. Returns the number of touching
// pairs; too_close is set when one is closer than the guard. The AVX-512 path
// (chosen at run time) and the portable path give the same result: the same
// IEEE operations.
std::size_t select_contacts(const PairTable& t, PeriodicBox box, const Particles& p, ContactBatch& b,
                            bool& too_close);

// The contact law on entries [0, n). Compiled for AVX-512, AVX2 and for
// baseline x86-64, chosen at run time: all give the same bits (IEEE
// operations lane by lane, no FMA), so results do not depend on the host.
// Particle velocities are read through the pair indices; the updated springs
// are written back to their table entries (b.k). too_close is set when a contact is
// closer than the guard (the AVX-512 path checks it here, the portable one
// in select_contacts).
void evaluate_contacts(const ContactParams& law, double dt, std::size_t n, ContactBatch& b, const Particles& p,
                       double* shear_x, double* shear_y, double* shear_z, bool& too_close);

// Sets p's forces and torques to the sums of the contacts [0, n), row by row
// in list order: fx[q] is 0 minus the contributions of earlier rows (q as
// partner), in row order, plus q's own row summed from 0; likewise every
// component. The sums of a plain pair loop.
void accumulate_contacts(std::size_t n, ContactBatch& b, Particles& p);

}  // namespace slipfork
