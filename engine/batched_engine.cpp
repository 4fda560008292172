#include "engine/batched_engine.hpp"
#include "engine/contact_law_avx512.hpp"
#include "engine/isa.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace slipfork {
namespace {


// The kernels are compiled for AVX-512, AVX2 and baseline x86-64, chosen by
// kernel_isa() (engine/isa.hpp). Every variant gives the same bits: IEEE
// operations lane by lane, no FMA (the build turns contraction off), selects
// instead of branches.

// How many pairs ahead the kernel prefetches a partner's lines; refresh_near
// pads the partners by as many.
constexpr int kLookAhead = 4;
constexpr std::size_t kRowScratch = 9 * 8;  // dx, dy, dz, 1/r, vtr, ccel, fn of eight lanes

// Everything the force kernel reads and writes, as plain pointers.
struct ForceArgs {
  int ng, width;
  const std::int32_t* row_start;
  const std::int32_t* partner;
  double* body;  // the particles' blocks (LaneField)
  const double* radius;
  double* pairs;  // the near pairs' blocks (NearPairConstant)
  double* scratch;  // kScratchRows x width
  double* overlap;  // per lane: 1 when a touching pair came closer than the guard
  double lx, ly, dt;
  ContactParams law;
  // The second half kick of the grains, which the AVX-512 kernel does row by
  // row as each grain's forces become final (the solo loop's operations),
  // and per lane the guard's finiteness sum out.
  const double *inv_mass, *inv_inertia;
  double* guard_sum;
  // drift_next: the next step's first half kick and drift too, with its skin
  // test and speed bound (lane_kick_of_width's first pass), right after the
  // second kick, when the caller runs another step
  bool drift_next;
  double *displacement, *fastest;
  // the AVX-512 kernel's per-row scratch: kRowScratch doubles and a touch
  // mask per pair of the longest row
  double* row_scratch;
  std::uint8_t* row_touch;
};

// Rows of the kernel's scratch: one pair's per-lane values.
enum Scratch { kDx, kDy, kDz, kRsq, kAfx, kAfy, kAfz, kAtx, kAty, kAtz, kScratchRows };

// The solo engine's compute_forces (gather, law, scatter) for every lane at
// once. Per lane, a touching pair does exactly what the solo engine does with
// it, in the same order; a pair that does not touch is selected away. Each
// loop runs over all L lanes, contiguous, and L is known at compile time, so
// every loop vectorises at full width with no remainder.
template <int L>
__attribute__((always_inline)) inline void lane_forces_of_width(const ForceArgs& a) {
  constexpr std::size_t S = particle_block(L), P = pair_block(L);
  const ContactParams law = a.law;
  const double dt = a.dt, lx = a.lx, ly = a.ly, hlx = 0.5 * a.lx, hly = 0.5 * a.ly;
  // the fields' first lines: disjoint parts of the blocks
  const double* __restrict x = a.body + kX * L;
  const double* __restrict y = a.body + kY * L;
  const double* __restrict z = a.body + kZ * L;
  const double* __restrict vx = a.body + kVx * L;
  const double* __restrict vy = a.body + kVy * L;
  const double* __restrict vz = a.body + kVz * L;
  const double* __restrict wx = a.body + kWx * L;
  const double* __restrict wy = a.body + kWy * L;
  const double* __restrict wz = a.body + kWz * L;
  double* __restrict fx = a.body + kFx * L;
  double* __restrict fy = a.body + kFy * L;
  double* __restrict fz = a.body + kFz * L;
  double* __restrict tx = a.body + kTx * L;
  double* __restrict ty = a.body + kTy * L;
  double* __restrict tz = a.body + kTz * L;
  double* __restrict overlap = a.overlap;
  double* __restrict row[kScratchRows];
  for (int r = 0; r < kScratchRows; ++r) row[r] = a.scratch + static_cast<std::size_t>(r) * L;
  double* __restrict dx = row[kDx];
  double* __restrict dy = row[kDy];
  double* __restrict dz = row[kDz];
  double* __restrict rsq = row[kRsq];
  double* __restrict afx = row[kAfx];
  double* __restrict afy = row[kAfy];
  double* __restrict afz = row[kAfz];
  double* __restrict atx = row[kAtx];
  double* __restrict aty = row[kAty];
  double* __restrict atz = row[kAtz];
  for (int i = 0; i < a.ng; ++i) {
    const double ri = a.radius[i];
    for (int l = 0; l < L; ++l) afx[l] = afy[l] = afz[l] = atx[l] = aty[l] = atz[l] = 0.0;
    const std::size_t pi = static_cast<std::size_t>(i) * S;
    for (int k = a.row_start[i]; k < a.row_start[i + 1]; ++k) {
      const int j = a.partner[k];
      const double rj = a.radius[j];
      const std::size_t pj = static_cast<std::size_t>(j) * S, pk = static_cast<std::size_t>(k) * P;
      const double* shared = a.pairs + pk + 3 * L;
      const double reach_sq = shared[kReachSq], guard = shared[kGuardSq], meff = shared[kMeff];
      const double* __restrict xi = x + pi;
      const double* __restrict xj = x + pj;
      const double* __restrict yi = y + pi;
      const double* __restrict yj = y + pj;
      const double* __restrict zi = z + pi;
      const double* __restrict zj = z + pj;
      double* __restrict sx = a.pairs + pk;
      double* __restrict sy = a.pairs + pk + L;
      double* __restrict sz = a.pairs + pk + 2 * L;
      std::uint64_t touching = 0;  // 8 bytes like the doubles, so the loop vectorises at full width
#pragma GCC ivdep
      for (int l = 0; l < L; ++l) {
        dx[l] = minimum_image(xi[l] - xj[l], lx, hlx);
        dy[l] = minimum_image(yi[l] - yj[l], ly, hly);
        dz[l] = zi[l] - zj[l];
        rsq[l] = dx[l] * dx[l] + dy[l] * dy[l] + dz[l] * dz[l];
        touching |= rsq[l] >= reach_sq ? 0 : 1;
      }
      if (touching == 0) {  // open in every lane: the springs are forgotten
        for (int l = 0; l < L; ++l) sx[l] = sy[l] = sz[l] = 0.0;
        continue;
      }
#pragma GCC ivdep
      for (int l = 0; l < L; ++l) {
        const std::size_t u = pi + l, v = pj + l;
        const bool touch = !(rsq[l] >= reach_sq);
        overlap[l] = touch && rsq[l] < guard ? 1.0 : overlap[l];
        double q0 = sx[l], q1 = sy[l], q2 = sz[l];
        const ContactResult c = evaluate_contact(law, dt, dx[l], dy[l], dz[l], rsq[l], ri, rj, meff, vx[u] - vx[v],
                                             vy[u] - vy[v], vz[u] - vz[v], wx[u], wy[u], wz[u], wx[v], wy[v], wz[v],
                                             q0, q1, q2);
        sx[l] = touch ? q0 : 0.0;
        sy[l] = touch ? q1 : 0.0;
        sz[l] = touch ? q2 : 0.0;
        afx[l] = touch ? afx[l] + c.fx : afx[l];
        afy[l] = touch ? afy[l] + c.fy : afy[l];
        afz[l] = touch ? afz[l] + c.fz : afz[l];
        atx[l] = touch ? atx[l] - ri * c.tx : atx[l];
        aty[l] = touch ? aty[l] - ri * c.ty : aty[l];
        atz[l] = touch ? atz[l] - ri * c.tz : atz[l];
        fx[v] = touch ? fx[v] - c.fx : fx[v];
        fy[v] = touch ? fy[v] - c.fy : fy[v];
        fz[v] = touch ? fz[v] - c.fz : fz[v];
        tx[v] = touch ? tx[v] - rj * c.tx : tx[v];
        ty[v] = touch ? ty[v] - rj * c.ty : ty[v];
        tz[v] = touch ? tz[v] - rj * c.tz : tz[v];
      }
    }
#pragma GCC ivdep
    for (int l = 0; l < L; ++l) {
      fx[pi + l] += afx[l];
      fy[pi + l] += afy[l];
      fz[pi + l] += afz[l];
      tx[pi + l] += atx[l];
      ty[pi + l] += aty[l];
      tz[pi + l] += atz[l];
    }
  }
}

// Velocity Verlet's half kicks of the grains, the solo engine's loops with
// the lane innermost, each fused with the passes that follow it there, so
// the lane arrays stream through the cache fewer times: the first (with the
// drift) clears the forces it has used and takes the skin test's largest
// displacement per lane; the second sums what the guard's finiteness test
// reads.
struct KickArgs {
  int ng, width;
  double* body;  // the particles' blocks (LaneField)
  const double *inv_mass, *inv_inertia;
  double* displacement;  // out (first kick): largest squared displacement since the build, per lane
  double* guard_sum;     // out (second kick): the guard's finiteness sum, per lane
  double* fastest;   // out (first kick): the grains' largest squared speed after it, per lane
  double dt;
};

template <int L>
__attribute__((always_inline)) inline void lane_kick_of_width(const KickArgs& a, bool first) {
  constexpr std::size_t S = particle_block(L);
  const double dt = a.dt, hdt = 0.5 * a.dt;
  double* __restrict x = a.body + kX * L;
  double* __restrict y = a.body + kY * L;
  double* __restrict z = a.body + kZ * L;
  double* __restrict vx = a.body + kVx * L;
  double* __restrict vy = a.body + kVy * L;
  double* __restrict vz = a.body + kVz * L;
  double* __restrict wx = a.body + kWx * L;
  double* __restrict wy = a.body + kWy * L;
  double* __restrict wz = a.body + kWz * L;
  double* __restrict fx = a.body + kFx * L;
  double* __restrict fy = a.body + kFy * L;
  double* __restrict fz = a.body + kFz * L;
  double* __restrict tx = a.body + kTx * L;
  double* __restrict ty = a.body + kTy * L;
  double* __restrict tz = a.body + kTz * L;
  const double* __restrict bx = a.body + kBuildX * L;
  const double* __restrict by = a.body + kBuildY * L;
  const double* __restrict bz = a.body + kBuildZ * L;
  double lane[L], fastest[L];
  for (int l = 0; l < L; ++l) lane[l] = fastest[l] = 0.0;
  for (int i = 0; i < a.ng; ++i) {
    const double dtfm = hdt * a.inv_mass[i];
    const double dtir = hdt * a.inv_inertia[i];
    const std::size_t p = static_cast<std::size_t>(i) * S;
    if (first) {
#pragma GCC ivdep
      for (int l = 0; l < L; ++l) {
        const std::size_t u = p + l;
        vx[u] += dtfm * fx[u];
        vy[u] += dtfm * fy[u];
        vz[u] += dtfm * fz[u];
        x[u] += dt * vx[u];
        y[u] += dt * vy[u];
        z[u] += dt * vz[u];
        wx[u] += dtir * tx[u];
        wy[u] += dtir * ty[u];
        wz[u] += dtir * tz[u];
        fx[u] = fy[u] = fz[u] = tx[u] = ty[u] = tz[u] = 0.0;
        const double dx = x[u] - bx[u], dy = y[u] - by[u], dz = z[u] - bz[u];
        lane[l] = std::max(lane[l], dx * dx + dy * dy + dz * dz);
        fastest[l] = std::max(fastest[l], vx[u] * vx[u] + vy[u] * vy[u] + vz[u] * vz[u]);
      }
    } else {
#pragma GCC ivdep
      for (int l = 0; l < L; ++l) {
        const std::size_t u = p + l;
        vx[u] += dtfm * fx[u];
        vy[u] += dtfm * fy[u];
        vz[u] += dtfm * fz[u];
        wx[u] += dtir * tx[u];
        wy[u] += dtir * ty[u];
        wz[u] += dtir * tz[u];
        lane[l] += x[u] + vx[u] + vz[u] + wx[u] + y[u] + z[u] + vy[u] + wy[u] + wz[u];
      }
    }
  }
  for (int l = 0; l < L; ++l) (first ? a.displacement : a.guard_sum)[l] = lane[l];
  if (first)
    for (int l = 0; l < L; ++l) a.fastest[l] = fastest[l];
}

#ifdef SLIPFORK_HAVE_AVX512_LAW
// lane_forces_of_width in AVX-512 intrinsics: eight lanes of one pair per
// vector, the law shared with the solo engine (contact_law_avx512.hpp), and
// per lane the same operations on the same values as the portable kernel.
// A width of 16 runs as two independent halves of eight lanes.
#define SLIPFORK_AVX512_FN __attribute__((target("avx512f,avx512vl,avx512dq")))
SLIPFORK_AVX512 __m512d lane_image(__m512d d, __m512d l, __m512d half, __m512d nhalf) {
  const __mmask8 above = _mm512_cmp_pd_mask(d, half, _CMP_GT_OQ);
  const __mmask8 below = _mm512_cmp_pd_mask(d, nhalf, _CMP_LT_OQ);
  return _mm512_mask_add_pd(_mm512_mask_sub_pd(d, above, d, l), below, d, l);
}

// p[l] -= v[l] in the lanes of `where`
SLIPFORK_AVX512 void subtract_where(double* p, __mmask8 where, __m512d v) {
  const __m512d old = _mm512_loadu_pd(p);
  _mm512_storeu_pd(p, _mm512_mask_sub_pd(old, where, old, v));
}
// p[l] += v[l] in every lane; returns the sums
SLIPFORK_AVX512 __m512d add_to(double* p, __m512d v) {
  const __m512d sum = _mm512_add_pd(_mm512_loadu_pd(p), v);
  _mm512_storeu_pd(p, sum);
  return sum;
}
// p[l] - q[l]
SLIPFORK_AVX512 __m512d difference(const double* p, const double* q) {
  return _mm512_sub_pd(_mm512_load_pd(p), _mm512_load_pd(q));
}
// v[l] + h[l] f[l]: a half kick of the velocities at v
SLIPFORK_AVX512 __m512d half_kick(const double* v, __m512d h, __m512d f) {
  return _mm512_add_pd(_mm512_loadu_pd(v), _mm512_mul_pd(h, f));
}


template <int L>
SLIPFORK_AVX512_FN void lane_forces_avx512(const ForceArgs& args) {
  // A local copy: the stores through its pointers cannot alias it, so its
  // fields need not be reloaded after each one.
  const ForceArgs a = args;
  constexpr std::size_t S = particle_block(L), P = pair_block(L);
  double* const body = a.body;
  // field f of the particle whose block (and half) starts at p
  auto at = [body](std::size_t p, int f) { return body + p + static_cast<std::size_t>(f) * L; };
  const avx512::LawConstants constants = avx512::law_constants(a.law, a.dt);
  const __m512d zero = constants.zero;
  const __m512d lx = _mm512_set1_pd(a.lx), hlx = _mm512_set1_pd(0.5 * a.lx), nhlx = _mm512_set1_pd(-(0.5 * a.lx));
  const __m512d ly = _mm512_set1_pd(a.ly), hly = _mm512_set1_pd(0.5 * a.ly), nhly = _mm512_set1_pd(-(0.5 * a.ly));
  const double hdt = 0.5 * a.dt;
  const __m512d dt = _mm512_set1_pd(a.dt);
  for (int half = 0; half < L; half += 8) {
    __mmask8 overlap = 0;
    __m512d guard_sum = zero, displacement = zero, fastest = zero;
    for (int i = 0; i < a.ng; ++i) {
      const double ri = a.radius[i];
      const __m512d radi = _mm512_set1_pd(ri);
      const std::size_t pi = static_cast<std::size_t>(i) * S + half;
      const __m512d xi = _mm512_load_pd(at(pi, kX)), yi = _mm512_load_pd(at(pi, kY)), zi = _mm512_load_pd(at(pi, kZ));
      __m512d afx = zero, afy = zero, afz = zero, atx = zero, aty = zero, atz = zero;
      // Two passes over the row: first, for every touching pair, the half of
      // the law that reads no spring (contact_motion8: the square root and
      // division of the distance, the relative velocity, the normal force),
      // pairs independent of each other, so their chains overlap; then the
      // springs, forces and sums (contact_springs8), in row order.
      const int row0 = a.row_start[i], row_end = a.row_start[i + 1];
      for (int k = row0; k < row_end; ++k) {
        const std::size_t pj = static_cast<std::size_t>(a.partner[k]) * S + half;
        double* const spring = a.pairs + static_cast<std::size_t>(k) * P + half;
        const double* const shared = a.pairs + static_cast<std::size_t>(k) * P + 3 * L;
        {  // the position and velocities of the partner a few pairs ahead: its block is rarely cached
          const std::size_t ahead = static_cast<std::size_t>(a.partner[k + kLookAhead]) * S + half;
          for (const int f : {kX, kY, kZ, kVx, kVy, kVz, kWx, kWy, kWz}) _mm_prefetch(reinterpret_cast<const char*>(at(ahead, f)), _MM_HINT_T0);
        }
        const __m512d dx = lane_image(_mm512_sub_pd(xi, _mm512_load_pd(at(pj, kX))), lx, hlx, nhlx);
        const __m512d dy = lane_image(_mm512_sub_pd(yi, _mm512_load_pd(at(pj, kY))), ly, hly, nhly);
        const __m512d dz = _mm512_sub_pd(zi, _mm512_load_pd(at(pj, kZ)));
        const __m512d rsq =
            _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
        const __mmask8 touch = _mm512_cmp_pd_mask(rsq, _mm512_set1_pd(shared[kReachSq]), _CMP_NGE_UQ);
        double* g = a.row_scratch + static_cast<std::size_t>(k - row0) * kRowScratch;
        a.row_touch[k - row0] = touch;
        if (touch == 0) {  // open in every lane: the springs are forgotten
          for (int c = 0; c < 3; ++c) _mm512_store_pd(spring + c * L, zero);
          continue;
        }
        overlap |= _mm512_mask_cmp_pd_mask(touch, rsq, _mm512_set1_pd(shared[kGuardSq]), _CMP_LT_OQ);
        const avx512::Distance d = avx512::distance(rsq);
        const avx512::PairConstants pair{_mm512_set1_pd(shared[kRadsum]), _mm512_set1_pd(shared[kMeffGn]),
                                         _mm512_set1_pd(shared[kDampT]), _mm512_set1_pd(shared[kSpringRatio])};
        const avx512::Motion8 m = avx512::contact_motion8(
            constants, dx, dy, dz, d, radi, _mm512_set1_pd(a.radius[a.partner[k]]), zero,
            difference(at(pi, kVx), at(pj, kVx)), difference(at(pi, kVy), at(pj, kVy)),
            difference(at(pi, kVz), at(pj, kVz)), _mm512_load_pd(at(pi, kWx)), _mm512_load_pd(at(pi, kWy)),
            _mm512_load_pd(at(pi, kWz)), _mm512_load_pd(at(pj, kWx)), _mm512_load_pd(at(pj, kWy)),
            _mm512_load_pd(at(pj, kWz)), &pair);
        _mm512_store_pd(g, dx);
        _mm512_store_pd(g + 8, dy);
        _mm512_store_pd(g + 16, dz);
        _mm512_store_pd(g + 24, d.rinv);
        _mm512_store_pd(g + 32, m.vtr1);
        _mm512_store_pd(g + 40, m.vtr2);
        _mm512_store_pd(g + 48, m.vtr3);
        _mm512_store_pd(g + 56, m.ccel);
        _mm512_store_pd(g + 64, m.fn);
      }
      for (int k = row0; k < row_end; ++k) {
        const __mmask8 touch = a.row_touch[k - row0];
        if (touch == 0) continue;
        const int j = a.partner[k];
        const std::size_t pj = static_cast<std::size_t>(j) * S + half;
        double* const spring = a.pairs + static_cast<std::size_t>(k) * P + half;
        const double* const shared = a.pairs + static_cast<std::size_t>(k) * P + 3 * L;
        const double* g = a.row_scratch + static_cast<std::size_t>(k - row0) * kRowScratch;
        __m512d s0 = _mm512_load_pd(spring), s1 = _mm512_load_pd(spring + L), s2 = _mm512_load_pd(spring + 2 * L);
        const __m512d radj = _mm512_set1_pd(a.radius[j]);
        const avx512::PairConstants pair{_mm512_set1_pd(shared[kRadsum]), _mm512_set1_pd(shared[kMeffGn]),
                                         _mm512_set1_pd(shared[kDampT]), _mm512_set1_pd(shared[kSpringRatio])};
        const avx512::Motion8 m{_mm512_load_pd(g + 32), _mm512_load_pd(g + 40), _mm512_load_pd(g + 48),
                                _mm512_load_pd(g + 56), _mm512_load_pd(g + 64)};
        const avx512::Law8 c = avx512::contact_springs8(constants, _mm512_load_pd(g), _mm512_load_pd(g + 8),
                                                        _mm512_load_pd(g + 16), _mm512_load_pd(g + 24), m, zero, s0,
                                                        s1, s2, &pair);
        _mm512_store_pd(spring, _mm512_maskz_mov_pd(touch, s0));
        _mm512_store_pd(spring + L, _mm512_maskz_mov_pd(touch, s1));
        _mm512_store_pd(spring + 2 * L, _mm512_maskz_mov_pd(touch, s2));
        afx = _mm512_mask_add_pd(afx, touch, afx, c.fx);
        afy = _mm512_mask_add_pd(afy, touch, afy, c.fy);
        afz = _mm512_mask_add_pd(afz, touch, afz, c.fz);
        atx = _mm512_mask_sub_pd(atx, touch, atx, _mm512_mul_pd(radi, c.tx));
        aty = _mm512_mask_sub_pd(aty, touch, aty, _mm512_mul_pd(radi, c.ty));
        atz = _mm512_mask_sub_pd(atz, touch, atz, _mm512_mul_pd(radi, c.tz));
        // the partner's sums: f - c.f, t - r_j c.t where the pair touches
        subtract_where(at(pj, kFx), touch, c.fx);
        subtract_where(at(pj, kFy), touch, c.fy);
        subtract_where(at(pj, kFz), touch, c.fz);
        subtract_where(at(pj, kTx), touch, _mm512_mul_pd(radj, c.tx));
        subtract_where(at(pj, kTy), touch, _mm512_mul_pd(radj, c.ty));
        subtract_where(at(pj, kTz), touch, _mm512_mul_pd(radj, c.tz));
      }
      // Grain i's sums are final now: rows after i pair only grains above i.
      // So its second half kick (lane_kick_of_width's) runs here, on lines
      // still in cache, and nothing after this row reads grain i again.
      const __m512d fx = add_to(at(pi, kFx), afx), fy = add_to(at(pi, kFy), afy), fz = add_to(at(pi, kFz), afz);
      const __m512d tx = add_to(at(pi, kTx), atx), ty = add_to(at(pi, kTy), aty), tz = add_to(at(pi, kTz), atz);
      const __m512d dtfm = _mm512_set1_pd(hdt * a.inv_mass[i]), dtir = _mm512_set1_pd(hdt * a.inv_inertia[i]);
      __m512d v[6] = {half_kick(at(pi, kVx), dtfm, fx), half_kick(at(pi, kVy), dtfm, fy),
                      half_kick(at(pi, kVz), dtfm, fz), half_kick(at(pi, kWx), dtir, tx),
                      half_kick(at(pi, kWy), dtir, ty), half_kick(at(pi, kWz), dtir, tz)};
      __m512d sum = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(xi, v[0]), v[2]), v[3]);
      sum = _mm512_add_pd(_mm512_add_pd(_mm512_add_pd(_mm512_add_pd(_mm512_add_pd(sum, yi), zi), v[1]), v[4]), v[5]);
      guard_sum = _mm512_add_pd(guard_sum, sum);
      if (a.drift_next) {
        const __m512d f[6] = {fx, fy, fz, tx, ty, tz};
        for (int c = 0; c < 6; ++c) v[c] = _mm512_add_pd(v[c], _mm512_mul_pd(c < 3 ? dtfm : dtir, f[c]));
        const __m512d x = _mm512_add_pd(xi, _mm512_mul_pd(dt, v[0]));
        const __m512d y = _mm512_add_pd(yi, _mm512_mul_pd(dt, v[1]));
        const __m512d z = _mm512_add_pd(zi, _mm512_mul_pd(dt, v[2]));
        _mm512_store_pd(at(pi, kX), x);
        _mm512_store_pd(at(pi, kY), y);
        _mm512_store_pd(at(pi, kZ), z);
        for (const int force : {kFx, kFy, kFz, kTx, kTy, kTz}) _mm512_store_pd(at(pi, force), zero);
        const __m512d dx = _mm512_sub_pd(x, _mm512_load_pd(at(pi, kBuildX)));
        const __m512d dy = _mm512_sub_pd(y, _mm512_load_pd(at(pi, kBuildY)));
        const __m512d dz = _mm512_sub_pd(z, _mm512_load_pd(at(pi, kBuildZ)));
        // std::max(m, d) is max_pd(d, m): m where d is NaN, as the loop has it
        displacement = _mm512_max_pd(
            _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz)),
            displacement);
        fastest = _mm512_max_pd(_mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(v[0], v[0]), _mm512_mul_pd(v[1], v[1])),
                                              _mm512_mul_pd(v[2], v[2])),
                                fastest);
      }
      for (int c = 0; c < 6; ++c) _mm512_store_pd(at(pi, kVx + c), v[c]);
    }
    _mm512_mask_storeu_pd(a.overlap + half, overlap, _mm512_set1_pd(1.0));
    _mm512_storeu_pd(a.guard_sum + half, guard_sum);
    if (a.drift_next) {
      _mm512_storeu_pd(a.displacement + half, displacement);
      _mm512_storeu_pd(a.fastest + half, fastest);
    }
  }
}
#endif

// The top plate's spheres follow each lane's plate (place_top_plate's
// expressions, lane by lane), and their fx and fz, the only force lines of
// theirs that are read (the plate's force), are cleared for the step's sums.
struct TopPlateArgs {
  int nt;
  const double *offset_x, *X, *Z, *VX, *VZ;  // per sphere; per lane
  double lx;
  double* body;  // the first sphere's block
};
template <int L>
__attribute__((always_inline)) inline void place_top_of_width(const TopPlateArgs& a) {
  const double* __restrict X = a.X;
  const double* __restrict Z = a.Z;
  const double* __restrict VX = a.VX;
  const double* __restrict VZ = a.VZ;
  double* __restrict x = a.body + kX * L;
  double* __restrict z = a.body + kZ * L;
  double* __restrict vx = a.body + kVx * L;
  double* __restrict vz = a.body + kVz * L;
  double* __restrict fx = a.body + kFx * L;
  double* __restrict fz = a.body + kFz * L;
  for (int k = 0; k < a.nt; ++k)
    for (int l = 0; l < L; ++l) {
      const std::size_t u = static_cast<std::size_t>(k) * particle_block(L) + l;
      x[u] = wrap_periodic(a.offset_x[k] + X[l], a.lx);
      z[u] = Z[l];
      vx[u] = VX[l];
      vz[u] = VZ[l];
      fx[u] = fz[u] = 0.0;
    }
}

// The plates' force sums, per lane the solo engine's (sum_plate_forces):
// sphere by sphere in order, over the lanes at once.
struct PlateSumArgs {
  int nt, nb;                         // nb: a loaded bottom plate's spheres (0 when fixed)
  const double *top, *bottom;         // the first top and bottom sphere's blocks
  double *sum_x, *sum_z, *bottom_z;   // out, per lane
};
template <int L>
__attribute__((always_inline)) inline void plate_sums_of_width(const PlateSumArgs& a) {
  constexpr std::size_t S = particle_block(L);
  double sum_x[L] = {}, sum_z[L] = {}, bottom_z[L] = {};
  for (int k = 0; k < a.nt; ++k) {
    const double* __restrict f = a.top + static_cast<std::size_t>(k) * S;
    for (int l = 0; l < L; ++l) {
      sum_x[l] += f[kFx * L + l];
      sum_z[l] += f[kFz * L + l];
    }
  }
  for (int k = 0; k < a.nb; ++k) {
    const double* __restrict f = a.bottom + static_cast<std::size_t>(k) * S;
    for (int l = 0; l < L; ++l) bottom_z[l] += f[kFz * L + l];
  }
  for (int l = 0; l < L; ++l) {
    a.sum_x[l] = sum_x[l];
    a.sum_z[l] = sum_z[l];
    a.bottom_z[l] = bottom_z[l];
  }
}
SLIPFORK_KERNEL_BODY void plate_sums_8_body(const PlateSumArgs& a) { plate_sums_of_width<8>(a); }
SLIPFORK_KERNEL_BODY void plate_sums_16_body(const PlateSumArgs& a) { plate_sums_of_width<16>(a); }
SLIPFORK_ISA_DISPATCH(void, plate_sums_8, (const PlateSumArgs& a), (a))
SLIPFORK_ISA_DISPATCH(void, plate_sums_16, (const PlateSumArgs& a), (a))

// Per listed pair, whether it is closer than r_i + r_j + margin in some
// lane: what refresh_near keeps.
template <int L>
__attribute__((always_inline)) inline void near_flags_of_width(int ng, const std::int32_t* row_start,
                                                               const std::int32_t* partner, const double* radius,
                                                               double margin, const double* __restrict body,
                                                               double lx, double ly, std::uint8_t* out) {
  constexpr std::size_t S = particle_block(L);
  const double* x = body + kX * L;
  const double* y = body + kY * L;
  const double* z = body + kZ * L;
  const double hlx = 0.5 * lx, hly = 0.5 * ly;
  for (int i = 0; i < ng; ++i)
    for (int k = row_start[i]; k < row_start[i + 1]; ++k) {
      const int j = partner[k];
      const double near = radius[i] + radius[j] + margin;
      const double near_sq = near * near;
      const double* xi = x + static_cast<std::size_t>(i) * S;
      const double* xj = x + static_cast<std::size_t>(j) * S;
      const double* yi = y + static_cast<std::size_t>(i) * S;
      const double* yj = y + static_cast<std::size_t>(j) * S;
      const double* zi = z + static_cast<std::size_t>(i) * S;
      const double* zj = z + static_cast<std::size_t>(j) * S;
      std::uint64_t any = 0;
      for (int l = 0; l < L; ++l) {
        const double dx = minimum_image(xi[l] - xj[l], lx, hlx);
        const double dy = minimum_image(yi[l] - yj[l], ly, hly);
        const double dz = zi[l] - zj[l];
        any |= dx * dx + dy * dy + dz * dz < near_sq ? 1 : 0;
      }
      out[k] = any != 0;
    }
}

SLIPFORK_KERNEL_BODY void place_top_8_body(const TopPlateArgs& a) { place_top_of_width<8>(a); }
SLIPFORK_KERNEL_BODY void place_top_16_body(const TopPlateArgs& a) { place_top_of_width<16>(a); }
SLIPFORK_ISA_DISPATCH(void, place_top_8, (const TopPlateArgs& a), (a))
SLIPFORK_ISA_DISPATCH(void, place_top_16, (const TopPlateArgs& a), (a))
SLIPFORK_KERNEL_BODY void near_flags_8_body(int ng, const std::int32_t* rs, const std::int32_t* pt, const double* r,
                                            double m, const double* body, double lx, double ly, std::uint8_t* out) {
  near_flags_of_width<8>(ng, rs, pt, r, m, body, lx, ly, out);
}
SLIPFORK_KERNEL_BODY void near_flags_16_body(int ng, const std::int32_t* rs, const std::int32_t* pt, const double* r,
                                             double m, const double* body, double lx, double ly, std::uint8_t* out) {
  near_flags_of_width<16>(ng, rs, pt, r, m, body, lx, ly, out);
}
SLIPFORK_ISA_DISPATCH(void, near_flags_8,
                      (int ng, const std::int32_t* rs, const std::int32_t* pt, const double* r, double m,
                       const double* body, double lx, double ly, std::uint8_t* out),
                      (ng, rs, pt, r, m, body, lx, ly, out))
SLIPFORK_ISA_DISPATCH(void, near_flags_16,
                      (int ng, const std::int32_t* rs, const std::int32_t* pt, const double* r, double m,
                       const double* body, double lx, double ly, std::uint8_t* out),
                      (ng, rs, pt, r, m, body, lx, ly, out))

// One set of variants per width: the kernels inline into each, compiled for its ISA.
SLIPFORK_KERNEL_BODY void lane_forces_8_body(const ForceArgs& a) { lane_forces_of_width<8>(a); }
SLIPFORK_KERNEL_BODY void lane_forces_16_body(const ForceArgs& a) { lane_forces_of_width<16>(a); }
SLIPFORK_KERNEL_BODY void lane_kick_8_body(const KickArgs& a, bool first) { lane_kick_of_width<8>(a, first); }
SLIPFORK_KERNEL_BODY void lane_kick_16_body(const KickArgs& a, bool first) { lane_kick_of_width<16>(a, first); }
SLIPFORK_ISA_DISPATCH(void, lane_forces_8, (const ForceArgs& a), (a))
SLIPFORK_ISA_DISPATCH(void, lane_forces_16, (const ForceArgs& a), (a))
SLIPFORK_ISA_DISPATCH(void, lane_kick_8, (const KickArgs& a, bool first), (a, first))
SLIPFORK_ISA_DISPATCH(void, lane_kick_16, (const KickArgs& a, bool first), (a, first))

// Returns whether it did the grains' second half kick (and, if asked, the
// next step's first) too: the AVX-512 kernel does, the portable one not.
bool lane_forces(const ForceArgs& a) {
#ifdef SLIPFORK_HAVE_AVX512_LAW
  if (kernel_isa() == Isa::Avx512) {
    a.width == 8 ? lane_forces_avx512<8>(a) : lane_forces_avx512<16>(a);
    return true;
  }
#endif
  a.width == 8 ? lane_forces_8(a) : lane_forces_16(a);
  return false;
}
void lane_kick(const KickArgs& a, bool first) { a.width == 8 ? lane_kick_8(a, first) : lane_kick_16(a, first); }


}  // namespace

BatchedEngine::BatchedEngine(const Engine& prototype, int lanes)
    : BatchedEngine(std::vector<const Engine*>(static_cast<std::size_t>(std::clamp(lanes, 0, kMaxLanes + 1)), &prototype)) {}

BatchedEngine::BatchedEngine(const std::vector<const Engine*>& prototypes)
    : lanes_(static_cast<int>(prototypes.size())), width_(width_for(lanes_)), stride_(particle_block(width_)),
      pair_stride_(pair_block(width_)) {
  if (lanes_ < 1 || lanes_ > kMaxLanes) throw std::invalid_argument("BatchedEngine takes 1 to 16 lanes");
  const Engine& prototype = *prototypes[0];
  for (const Engine* lane : prototypes) {
    if (lane->drive_velocity() != 0.0 || lane->viscous_damping() != 0.0 || lane->has_plate_forcing())
      throw std::invalid_argument("BatchedEngine copies a replica engine: drive stopped, no damping, no forcing");
    if (lane != &prototype && (!differing_keys(lane->config(), prototype.config()).empty() ||
                               lane->particles().radius != prototype.particles().radius ||
                               lane->particles().n_bottom != prototype.particles().n_bottom))
      throw std::invalid_argument("BatchedEngine's lanes must be replicas of one scene");
  }
  // padding lanes copy lane 0, so they never widen the shared list
  auto source = [&](int l) -> const Engine& { return *prototypes[static_cast<std::size_t>(l < lanes_ ? l : 0)]; };
  const Config& c = prototype.config();
  const Particles& p = prototype.particles();
  const TopPlate& plate = prototype.plate();
  ng_ = p.n_grains;
  nb_ = p.n_bottom;
  nt_ = p.n_top;
  n_ = p.total();
  box_ = {c.box.lx, c.box.ly};
  law_ = prototype.contact_params();
  dt_ = prototype.dt();
  // the solo engine's own expressions, so every constant has its bits
  skin_ = c.neighbour.skin;
  kd_ = c.drive.kd;
  load_force_ = c.load.p0 * box_.lx * box_.ly;
  overlap_guard_sq_ = (1.0 - c.guard.max_overlap) * (1.0 - c.guard.max_overlap);
  bottom_height_ = prototype.bottom_height();
  plate_mass_ = plate.mass;

  radius_ = p.radius;
  inv_mass_ = p.inv_mass;
  inv_inertia_ = p.inv_inertia;
  contact_inv_mass_ = p.contact_inv_mass;
  offset_x_ = plate.offset_x;
  offset_y_ = plate.offset_y;

  const std::size_t L = static_cast<std::size_t>(width_);
  body_.assign(static_cast<std::size_t>(n_) * stride_, 0.0);
#define SLIPFORK_LANE_FIELD(name) &name##_,
  double** const field[kLaneFields] = {SLIPFORK_GRAIN_MOTION(SLIPFORK_LANE_FIELD) SLIPFORK_GRAIN_BUILD(SLIPFORK_LANE_FIELD)};
#undef SLIPFORK_LANE_FIELD
  for (int f = 0; f < kLaneFields; ++f) *field[f] = body_.data() + static_cast<std::size_t>(f) * L;
#define SLIPFORK_LANE_IMAGES(name) name##_.resize(p.name.size() * L);
  SLIPFORK_GRAIN_IMAGES(SLIPFORK_LANE_IMAGES)
#undef SLIPFORK_LANE_IMAGES
#define SLIPFORK_LANE_PLATE(name) name##_.resize(L);
  SLIPFORK_TOP_PLATE_BODY(SLIPFORK_LANE_PLATE)
#undef SLIPFORK_LANE_PLATE
  build_X_.resize(L);
  build_Z_.resize(L);
  start_step_.resize(L);
  anchor_.resize(L);
  anchor0_.resize(L);
  rng_.resize(L);
  bottom_loaded_ = prototype.bottom_plate().loaded;
  if (bottom_loaded_) {
    bottom_mass_ = prototype.bottom_plate().mass;
    bottom_offset_z_ = prototype.bottom_plate().offset_z;
#define SLIPFORK_LANE_BOTTOM(name) name##b_.resize(L);
    SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_LANE_BOTTOM)
#undef SLIPFORK_LANE_BOTTOM
    build_Zb_.resize(L);
  }
  // each lane's motion (plate spheres too), the grains' build positions and
  // images, its plates and what capture() passes on, from its prototype
  for (int l = 0; l < width_; ++l) {
    const Engine& e = source(l);
    const Particles& q = e.particles();
    const TopPlate& top = e.plate();
    const DynamicState state = e.capture();
#define SLIPFORK_PARTICLE_VALUES(name) &q.name,
#define SLIPFORK_STATE_VALUES(name) &state.name,
    const std::vector<double>* const values[kLaneFields] = {SLIPFORK_GRAIN_MOTION(SLIPFORK_PARTICLE_VALUES)
                                                                SLIPFORK_GRAIN_BUILD(SLIPFORK_STATE_VALUES)};
#undef SLIPFORK_PARTICLE_VALUES
#undef SLIPFORK_STATE_VALUES
    for (int f = 0; f < kLaneFields; ++f)
      for (std::size_t i = 0; i < values[f]->size(); ++i) (*field[f])[i * stride_ + static_cast<std::size_t>(l)] = (*values[f])[i];
#define SLIPFORK_LANE_IMAGES(name) \
  for (std::size_t i = 0; i < q.name.size(); ++i) name##_[i * L + static_cast<std::size_t>(l)] = q.name[i];
    SLIPFORK_GRAIN_IMAGES(SLIPFORK_LANE_IMAGES)
#undef SLIPFORK_LANE_IMAGES
#define SLIPFORK_LANE_PLATE(name) name##_[l] = top.name;
    SLIPFORK_TOP_PLATE_BODY(SLIPFORK_LANE_PLATE)
#undef SLIPFORK_LANE_PLATE
    build_X_[l] = state.build_X;
    build_Z_[l] = state.build_Z;
    start_step_[l] = e.step_count();
    anchor_[l] = e.anchor();  // constant: the drive is stopped
    anchor0_[l] = state.anchor0;
    rng_[l] = state.rng;
    if (bottom_loaded_) {
      const BottomPlate& bottom = e.bottom_plate();
#define SLIPFORK_LANE_BOTTOM(name) name##b_[l] = bottom.name;
      SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_LANE_BOTTOM)
#undef SLIPFORK_LANE_BOTTOM
      build_Zb_[l] = state.bottom_plate->build_Z;
    }
  }
  forcing_.assign(L, nullptr);
  forcing_bottom_.assign(L, 0);
  overlap_flag_.assign(L, 0);
  rebuilding_.assign(L, 0);
  worst_.assign(L, 0.0);
  guard_sum_.assign(L, 0.0);
  fastest_.assign(L, 0.0);
  travel_.assign(L, 0.0);
  near_margin_ = kBatchedNearMarginPerSkin * skin_;

  reference_.resize(ng_, nb_, nt_);
  reference_.radius = radius_;
  for (int i = ng_; i < n_; ++i) {  // the bottom plate's x and y never change (nor its z when fixed)
    reference_.x[i] = p.x[i];
    reference_.y[i] = p.y[i];
    reference_.z[i] = p.z[i];
  }
  // One prototype's list is every lane's list when they all start at its
  // build; otherwise the union of the lanes' lists, each lane's springs
  // carried from its own.
  const bool one_build = std::all_of(prototypes.begin(), prototypes.end(), [&](const Engine* e) { return e == &prototype; });
  if (one_build) {
    const NeighbourList& list = prototype.neighbours();
    row_start_ = list.row_start();
    partner_ = list.partner();
  } else {
    build_union();
    row_start_ = builder_.row_start();
    partner_ = builder_.partner();
  }
  shear_x_.assign(partner_.size() * L, 0.0);
  shear_y_.assign(partner_.size() * L, 0.0);
  shear_z_.assign(partner_.size() * L, 0.0);
  for (int l = 0; l < width_; ++l) {
    const NeighbourList& list = source(l).neighbours();
    carry_springs(list.row_start(), list.partner(), list.shear_x().data(), list.shear_y().data(),
                  list.shear_z().data(), false, l);
  }
  scratch_.assign(kScratchRows * L, 0.0);
  refresh_near();
}

void BatchedEngine::set_plate_forcing(int lane, Engine::PlateForcing forcing, bool bottom_too) {
  forcing_.at(static_cast<std::size_t>(lane)) = std::move(forcing);
  forcing_bottom_.at(static_cast<std::size_t>(lane)) = bottom_too && bottom_loaded_;
}

void BatchedEngine::place_bottom_plates() {
  if (!bottom_loaded_) return;
  const double* __restrict Zb = Zb_.data();
  const double* __restrict VZb = VZb_.data();
  for (int k = 0; k < nb_; ++k) {
    double* __restrict z = z_ + at(ng_ + k, 0);
    double* __restrict vz = vz_ + at(ng_ + k, 0);
    double* __restrict fz = fz_ + at(ng_ + k, 0);
    const double offset = bottom_offset_z_[k];
    for (int l = 0; l < width_; ++l) {
      z[l] = Zb[l] + offset;  // place_bottom_plate's expression
      vz[l] = VZb[l];
      fz[l] = 0.0;  // the one force line of theirs that is read (the plate's force)
    }
  }
}

void BatchedEngine::place_top_plates() {
  const TopPlateArgs args{nt_,        offset_x_.data(), X_.data(), Z_.data(), VX_.data(), VZ_.data(),
                          box_.lx, &body_[at(ng_ + nb_, 0)]};
  (width_ == 8 ? place_top_8 : place_top_16)(args);
}

void BatchedEngine::mark_rebuilds() {
  // The solo engine's skin test, per lane; worst_ holds the grains' largest
  // squared displacement since the lane's build (from the first kick).
  const double limit = 0.25 * skin_ * skin_;
  for (int l = 0; l < width_; ++l) {
    const double dX = X_[l] - build_X_[l], dZ = Z_[l] - build_Z_[l];
    rebuilding_[l] = dX * dX + dZ * dZ > limit || worst_[l] > limit;
    if (bottom_loaded_) {
      const double dZb = Zb_[l] - build_Zb_[l];
      rebuilding_[l] = rebuilding_[l] || dZb * dZb > limit;
    }
  }
}

void BatchedEngine::rebuild_lane(int l) {
  for (int i = 0; i < ng_; ++i) {
    const std::size_t u = at(i, l);
    wrap_counting_image(x_[u], image_x_[lane_at(i, l)], box_.lx);
    wrap_counting_image(y_[u], image_y_[lane_at(i, l)], box_.ly);
    build_x_[u] = x_[u];
    build_y_[u] = y_[u];
    build_z_[u] = z_[u];
  }
  build_X_[l] = X_[l];
  build_Z_[l] = Z_[l];
  if (bottom_loaded_) build_Zb_[l] = Zb_[l];
}

void BatchedEngine::build_union() {
  // Reference positions: per coordinate, the middle of the lanes' build
  // positions (relative to lane 0 at the nearest image). Every lane's solo
  // list holds the pairs closer than r_i + r_j + skin at its own build
  // positions, which lie within `spread` of the reference; widening the skin
  // by 2 spread (and a margin far above rounding) lists a superset of all.
  double spread_sq = 0;
  auto middle = [&](const double* b, double l, double& mid) {
    // b: one coordinate of one particle over the lanes; l = 0: not periodic
    double lo = 0, hi = 0;
    for (int q = 1; q < width_; ++q) {
      const double d = l > 0 ? minimum_image(b[q] - b[0], l, 0.5 * l) : b[q] - b[0];
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    mid = b[0] + 0.5 * (lo + hi);
    if (l > 0) mid = wrap_periodic(mid, l);
    return 0.5 * (hi - lo);
  };
  for (int i = 0; i < ng_; ++i) {
    const std::size_t u = at(i, 0);
    const double hx = middle(&build_x_[u], box_.lx, reference_.x[i]);
    const double hy = middle(&build_y_[u], box_.ly, reference_.y[i]);
    const double hz = middle(&build_z_[u], 0.0, reference_.z[i]);
    spread_sq = std::max(spread_sq, hx * hx + hy * hy + hz * hz);
  }
  double plate_X = 0, plate_Z = 0;
  const double hX = middle(build_X_.data(), 0.0, plate_X), hZ = middle(build_Z_.data(), 0.0, plate_Z);
  spread_sq = std::max(spread_sq, hX * hX + hZ * hZ);
  for (int k = 0; k < nt_; ++k) {
    const int i = ng_ + nb_ + k;
    reference_.x[i] = wrap_periodic(offset_x_[k] + plate_X, box_.lx);
    reference_.y[i] = offset_y_[k];
    reference_.z[i] = plate_Z;
  }
  if (bottom_loaded_) {
    double bottom_Z = 0;
    const double hZb = middle(build_Zb_.data(), 0.0, bottom_Z);
    spread_sq = std::max(spread_sq, hZb * hZb);
    for (int k = 0; k < nb_; ++k) reference_.z[ng_ + k] = bottom_Z + bottom_offset_z_[k];
  }
  builder_.build(reference_, box_, skin_ + 2.0 * std::sqrt(spread_sq) + 1e-9);
}

void BatchedEngine::carry_springs(const std::vector<std::int32_t>& from_row_start,
                                  const std::vector<std::int32_t>& from_partner, const double* sx, const double* sy,
                                  const double* sz, bool all_lanes, int lane) {
  // both lists sorted by partner within a row
  const std::size_t L = static_cast<std::size_t>(width_);
  const std::size_t count = all_lanes ? L : 1, to = all_lanes ? 0 : static_cast<std::size_t>(lane);
  for (int i = 0; i < ng_; ++i) {
    int old = from_row_start[i];
    const int old_end = from_row_start[i + 1];
    for (int k = row_start_[i]; k < row_start_[i + 1]; ++k) {
      while (old < old_end && from_partner[old] < partner_[k]) ++old;
      if (old < old_end && from_partner[old] == partner_[k]) {
        const std::size_t from = static_cast<std::size_t>(old) * count, dst = static_cast<std::size_t>(k) * L + to;
        std::copy_n(sx + from, count, shear_x_.begin() + dst);
        std::copy_n(sy + from, count, shear_y_.begin() + dst);
        std::copy_n(sz + from, count, shear_z_.begin() + dst);
      }
    }
  }
}

void BatchedEngine::rebuild_shared_list() {
  build_union();
  store_near_springs();

  // Carry each lane's springs over to the new slots (both lists sorted by j).
  old_row_start_.swap(row_start_);
  old_partner_.swap(partner_);
  old_sx_.swap(shear_x_);
  old_sy_.swap(shear_y_);
  old_sz_.swap(shear_z_);
  row_start_ = builder_.row_start();
  partner_ = builder_.partner();
  const std::size_t L = static_cast<std::size_t>(width_);
  shear_x_.assign(partner_.size() * L, 0.0);
  shear_y_.assign(partner_.size() * L, 0.0);
  shear_z_.assign(partner_.size() * L, 0.0);
  carry_springs(old_row_start_, old_partner_, old_sx_.data(), old_sy_.data(), old_sz_.data(), true, 0);
  ++builds_;
  refresh_near();
}

void BatchedEngine::store_near_springs() {
  const std::size_t L = static_cast<std::size_t>(width_);
  for (std::size_t e = 0; e < near_slot_.size(); ++e) {
    const std::size_t k = static_cast<std::size_t>(near_slot_[e]);
    const auto springs = near_blocks_.begin() + e * pair_stride_;
    std::copy_n(springs, L, shear_x_.begin() + k * L);
    std::copy_n(springs + L, L, shear_y_.begin() + k * L);
    std::copy_n(springs + 2 * L, L, shear_z_.begin() + k * L);
  }
}

void BatchedEngine::refresh_near() {
  // The list's springs are current here (constructor, or after the build's carry-over).
  const std::size_t L = static_cast<std::size_t>(width_);
  near_row_start_.assign(1, 0);
  near_partner_.clear();
  near_slot_.clear();
  near_blocks_.clear();
  near_flag_.resize(partner_.size());
  (width_ == 8 ? near_flags_8 : near_flags_16)(ng_, row_start_.data(), partner_.data(), radius_.data(), near_margin_,
                                              body_.data(), box_.lx, box_.ly, near_flag_.data());
  for (int i = 0; i < ng_; ++i) {
    for (int k = row_start_[i]; k < row_start_[i + 1]; ++k) {
      const int j = partner_[k];
      const std::size_t pk = static_cast<std::size_t>(k) * L;
      if (!near_flag_[k]) {  // open in every lane now, as the force kernel would leave it
        std::fill_n(shear_x_.begin() + pk, L, 0.0);
        std::fill_n(shear_y_.begin() + pk, L, 0.0);
        std::fill_n(shear_z_.begin() + pk, L, 0.0);
        continue;
      }
      near_partner_.push_back(j);
      near_slot_.push_back(k);
      const double radsum = radius_[i] + radius_[j];
      const double meff = 1.0 / (contact_inv_mass_[i] + contact_inv_mass_[j]);
      for (const LaneArray* shear : {&shear_x_, &shear_y_, &shear_z_})
        near_blocks_.insert(near_blocks_.end(), shear->begin() + pk, shear->begin() + pk + L);
      const double shared[kPairConstantLine] = {radsum, radsum * radsum, overlap_guard_sq_ * radsum * radsum, meff,
                                                meff * law_.gamma_n, meff * law_.gamma_t, meff * law_.gamma_t / law_.kt, 0.0};
      near_blocks_.insert(near_blocks_.end(), shared, shared + kPairConstantLine);
    }
    near_row_start_.push_back(static_cast<std::int32_t>(near_partner_.size()));
  }
  near_partner_.resize(near_partner_.size() + kLookAhead, 0);  // what the look-ahead reads past the last row
  std::size_t longest = 0;
  for (int i = 0; i < ng_; ++i)
    longest = std::max(longest, static_cast<std::size_t>(near_row_start_[i + 1] - near_row_start_[i]));
  if (row_touch_.size() < longest) {
    row_touch_.resize(longest);
    row_scratch_.resize(longest * kRowScratch);
  }
  std::fill(travel_.begin(), travel_.end(), 0.0);
  ++near_refreshes_;
}

bool BatchedEngine::compute_forces(bool drift_next) {
  // The grains' forces were cleared by the first kick, the plates' that are
  // read by their placing (place_top_plates, place_bottom_plates): the rest
  // sum up unread.
  std::fill(overlap_flag_.begin(), overlap_flag_.end(), 0);
  const ForceArgs args{ng_,
                       width_,
                       near_row_start_.data(),
                       near_partner_.data(),
                       body_.data(),
                       radius_.data(),
                       near_blocks_.data(),
                       scratch_.data(),
                       overlap_flag_.data(),
                       box_.lx,
                       box_.ly,
                       dt_,
                       law_,
                       inv_mass_.data(),
                       inv_inertia_.data(),
                       guard_sum_.data(),
                       drift_next,
                       worst_.data(),
                       fastest_.data(),
                       row_scratch_.data(),
                       row_touch_.data()};
  return lane_forces(args);
}

void BatchedEngine::advance(bool another) {
  const double dt = dt_, hdt = 0.5 * dt_;
  const KickArgs kick{ng_,           width_,       body_.data(),     inv_mass_.data(), inv_inertia_.data(),
                      worst_.data(), guard_sum_.data(), fastest_.data(), dt};
  if (!grains_drifted_) lane_kick(kick, true);
  grains_drifted_ = false;
  for (int l = 0; l < width_; ++l) {
    VX_[l] += hdt * FX_[l] / plate_mass_;
    VZ_[l] += hdt * FZ_[l] / plate_mass_;
    X_[l] += dt * VX_[l];
    Z_[l] += dt * VZ_[l];
  }
  if (bottom_loaded_) {
    for (int l = 0; l < width_; ++l) {
      VZb_[l] += hdt * FZb_[l] / bottom_mass_;
      Zb_[l] += dt * VZb_[l];
    }
    place_bottom_plates();
  }
  ++step_;
  place_top_plates();

  mark_rebuilds();
  if (std::find(rebuilding_.begin(), rebuilding_.end(), 1) != rebuilding_.end()) {
    for (int l = 0; l < width_; ++l)
      if (rebuilding_[l]) rebuild_lane(l);
    rebuild_shared_list();  // refreshes the near pairs too
  } else {
    // Each body moved at most dt times its speed this step; the factor and
    // the term added cover the rounding of the drift and of this bound.
    bool stale = false;
    for (int l = 0; l < width_; ++l) {
      double fastest = std::max(fastest_[l], VX_[l] * VX_[l] + VZ_[l] * VZ_[l]);
      if (bottom_loaded_) fastest = std::max(fastest, VZb_[l] * VZb_[l]);
      travel_[l] += dt * std::sqrt(fastest) * (1.0 + 1e-9) + 1e-12;
      stale |= travel_[l] > 0.5 * near_margin_;
    }
    if (stale) {
      store_near_springs();
      refresh_near();
    }
  }

  const bool kicked = compute_forces(another);

  double sum_x[kMaxLanes], sum_z[kMaxLanes], bottom_z[kMaxLanes];
  const PlateSumArgs sums{nt_, bottom_loaded_ ? nb_ : 0, &body_[at(ng_ + nb_, 0)], &body_[at(ng_, 0)],
                          sum_x, sum_z, bottom_z};
  (width_ == 8 ? plate_sums_8 : plate_sums_16)(sums);
  for (int l = 0; l < width_; ++l) {
    FX_[l] = sum_x[l] + -kd_ * (X_[l] - anchor_[l]);
    FZ_[l] = sum_z[l] - load_force_;
    if (bottom_loaded_) FZb_[l] = bottom_z[l] + load_force_;
    if (forcing_[l]) {
      double extra_x = 0, extra_z = 0;
      forcing_[l](start_step_[l] + step_, extra_x, extra_z);
      FX_[l] += extra_x;
      FZ_[l] += extra_z;
      if (forcing_bottom_[l]) FZb_[l] -= extra_z;
    }
  }
  if (!kicked) lane_kick(kick, false);
  grains_drifted_ = kicked && another;
  for (int l = 0; l < width_; ++l) {
    VX_[l] += hdt * FX_[l] / plate_mass_;
    VZ_[l] += hdt * FZ_[l] / plate_mass_;
  }
  if (bottom_loaded_)
    for (int l = 0; l < width_; ++l) VZb_[l] += hdt * FZb_[l] / bottom_mass_;
  check_guard();
}

void BatchedEngine::check_guard() {
  // The solo engine's finiteness test, per lane: guard_sum_ holds the
  // grains' sum from the second kick (only whether the sum is finite matters).
  for (int l = 0; l < width_; ++l) {
    double sum = X_[l] + Z_[l] + VX_[l] + VZ_[l] + guard_sum_[l];
    if (bottom_loaded_) sum += Zb_[l] + VZb_[l];
    if (!std::isfinite(sum) || overlap_flag_[l] != 0.0) {
      std::ostringstream msg;
      msg << "step " << start_step_[l] + step_ << ": lane " << l << " of a batch "
          << (overlap_flag_[l] != 0.0 ? "overlaps above the guard" : "is non-finite");
      throw SimulationError(msg.str());
    }
  }
}

void BatchedEngine::grain_columns(int l, std::vector<double>& heights, std::vector<double>& x_unwrapped) const {
  heights.resize(ng_);
  x_unwrapped.resize(ng_);
  const double bottom = bottom_Z(l);
  for (int i = 0; i < ng_; ++i) {
    const std::size_t u = at(i, l);
    heights[i] = z_[u] - bottom;
    x_unwrapped[i] = x_[u] + box_.lx * image_x_[lane_at(i, l)];
  }
}

DynamicState BatchedEngine::capture(int l) const {
  DynamicState s;
  s.step = start_step_[l] + step_;
  auto lane = [&](const auto& v, auto& out, auto position) {
    out.resize(ng_);
    for (int i = 0; i < ng_; ++i) out[i] = v[position(i, l)];
  };
  auto in_block = [this](int i, int lane_index) { return at(i, lane_index); };
  auto in_lanes = [this](int i, int lane_index) { return lane_at(i, lane_index); };
#define SLIPFORK_STORE_BLOCK(name) lane(name##_, s.name, in_block);
  SLIPFORK_GRAIN_MOTION(SLIPFORK_STORE_BLOCK)
  SLIPFORK_GRAIN_BUILD(SLIPFORK_STORE_BLOCK)
#undef SLIPFORK_STORE_BLOCK
#define SLIPFORK_STORE_IMAGES(name) lane(name##_, s.name, in_lanes);
  SLIPFORK_GRAIN_IMAGES(SLIPFORK_STORE_IMAGES)
#undef SLIPFORK_STORE_IMAGES
#define SLIPFORK_STORE_PLATE(name) s.name = name##_[l];
  SLIPFORK_TOP_PLATE_BODY(SLIPFORK_STORE_PLATE)
  s.build_X = build_X_[l];
  s.build_Z = build_Z_[l];
#undef SLIPFORK_STORE_PLATE
  s.anchor0 = anchor0_[l];
  if (bottom_loaded_) {
    s.bottom_plate.emplace();
#define SLIPFORK_STORE_BOTTOM(name) s.bottom_plate->name = name##b_[l];
    SLIPFORK_BOTTOM_PLATE_BODY(SLIPFORK_STORE_BOTTOM)
    SLIPFORK_BOTTOM_PLATE_BUILD(SLIPFORK_STORE_BOTTOM)
#undef SLIPFORK_STORE_BOTTOM
  }
  // the springs that are not zero, keyed by (i, j) in list order: the solo
  // list's order too, since both are sorted and hold every touching pair
  // (all among the near pairs, which hold the springs)
  for (int i = 0; i < ng_; ++i)
    for (int e = near_row_start_[i]; e < near_row_start_[i + 1]; ++e) {
      const double* spring = &near_blocks_[static_cast<std::size_t>(e) * pair_stride_ + l];
      const double sx = spring[0], sy = spring[width_], sz = spring[2 * width_];
      if (sx != 0.0 || sy != 0.0 || sz != 0.0) {
        s.contact_i.push_back(i);
        s.contact_j.push_back(near_partner_[e]);
        s.contact_sx.push_back(sx);
        s.contact_sy.push_back(sy);
        s.contact_sz.push_back(sz);
      }
    }
  s.rng = rng_[l];
  return s;
}

}  // namespace slipfork
