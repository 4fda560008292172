#include "engine/contact_batch.hpp"
#include "engine/contact_law_avx512.hpp"
#include "engine/isa.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SLIPFORK_X86_DISPATCH 1
#include <immintrin.h>
// GCC 12 warns about its own _mm512_undefined_pd inside the intrinsics
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace slipfork {

void ContactBatch::prepare(const NeighbourList& list, const Particles& p, double guard, double near_margin) {
  const std::size_t np = list.pairs();
  const std::size_t cap = np + 8;  // the AVX-512 selection stores whole vectors past the last entry
  for (auto* v : {&i, &j, &k}) v->resize(cap);
  for (auto* v : {&dx, &dy, &dz, &rsq, &meff, &sx, &sy, &sz}) v->resize(cap);
  for (auto* v : {&near_slot, &near_i, &near_j}) v->resize(cap);
  for (auto* v : {&near_reach_sq, &near_guard_sq, &near_meff, &near_sx, &near_sy, &near_sz}) v->resize(cap);
  near_n = 0;
  for (auto* v : {&fi8, &fj8}) v->resize(8 * cap);
  force8.resize(8 * static_cast<std::size_t>(p.total()));
  pos4.resize(4 * static_cast<std::size_t>(p.total()));
  slot_i.resize(np);
  slot_reach_sq.resize(np);
  slot_guard_sq.resize(np);
  guard_sq = guard;
  // the row sums start from zero; accumulate_contacts leaves them zero again
  std::fill(force8.begin(), force8.end(), 0.0);
  slot_meff.resize(np);
  slot_near_sq.resize(np);
  const auto& row = list.row_start();
  const auto& partner = list.partner();
  const double* rad = p.radius.data();
  const double* cim = p.contact_inv_mass.data();
  for (int a = 0; a < list.rows(); ++a)
    for (int s = row[a]; s < row[a + 1]; ++s) {
      const int b = partner[s];
      // the very expressions the step evaluated per pair before: the same bits
      const double radsum = rad[a] + rad[b];
      slot_i[s] = a;
      slot_reach_sq[s] = radsum * radsum;
      slot_guard_sq[s] = guard * radsum * radsum;
      slot_meff[s] = 1.0 / (cim[a] + cim[b]);
      slot_near_sq[s] = (radsum + near_margin) * (radsum + near_margin);
    }
}

void ContactBatch::refresh_near(NeighbourList& list, PeriodicBox box, const Particles& p) {
  const std::size_t np = list.pairs();
  const std::int32_t* partner = list.partner().data();
  double* lsx = list.shear_x().data();
  double* lsy = list.shear_y().data();
  double* lsz = list.shear_z().data();
  std::size_t n = 0;
  for (std::size_t s = 0; s < np; ++s) {
    const int a = slot_i[s], b = partner[s];
    double ddx, ddy, ddz;
    const double r2 = box.separation(p.x.data(), p.y.data(), p.z.data(), a, b, ddx, ddy, ddz);
    if (r2 < slot_near_sq[s]) {
      near_slot[n] = static_cast<std::int32_t>(s);
      near_i[n] = a;
      near_j[n] = b;
      near_reach_sq[n] = slot_reach_sq[s];
      near_guard_sq[n] = slot_guard_sq[s];
      near_meff[n] = slot_meff[s];
      near_sx[n] = lsx[s];
      near_sy[n] = lsy[s];
      near_sz[n] = lsz[s];
      ++n;
    } else {
      lsx[s] = lsy[s] = lsz[s] = 0.0;  // open now, as the selection would leave it
    }
  }
  near_n = n;
}

void ContactBatch::store_near_springs(NeighbourList& list) const {
  double* lsx = list.shear_x().data();
  double* lsy = list.shear_y().data();
  double* lsz = list.shear_z().data();
  for (std::size_t e = 0; e < near_n; ++e) {
    lsx[near_slot[e]] = near_sx[e];
    lsy[near_slot[e]] = near_sy[e];
    lsz[near_slot[e]] = near_sz[e];
  }
}

PairTable ContactBatch::near_table() {
  return {near_n,          near_i.data(),    near_j.data(),  near_reach_sq.data(), near_guard_sq.data(),
          near_meff.data(), near_sx.data(), near_sy.data(), near_sz.data()};
}


namespace {

std::size_t select_portable(const PairTable& t, PeriodicBox box, const Particles& p, ContactBatch& b,
                            bool& too_close) {
  const std::size_t np = t.n;
  const std::int32_t* __restrict own = t.own;
  const std::int32_t* __restrict partner = t.partner;
  const double* __restrict reach = t.reach_sq;
  const double* __restrict guard = t.guard_sq;
  const double* __restrict smeff = t.meff;
  double* __restrict shear_x = t.sx;
  double* __restrict shear_y = t.sy;
  double* __restrict shear_z = t.sz;
  const double* x = p.x.data();
  const double* y = p.y.data();
  const double* z = p.z.data();
  std::int32_t *__restrict bi = b.i.data(), *__restrict bj = b.j.data(), *__restrict bk = b.k.data();
  double *__restrict bdx = b.dx.data(), *__restrict bdy = b.dy.data(), *__restrict bdz = b.dz.data();
  double *__restrict brsq = b.rsq.data(), *__restrict bmeff = b.meff.data();
  double *__restrict bsx = b.sx.data(), *__restrict bsy = b.sy.data(), *__restrict bsz = b.sz.data();
  bool close = false;
  std::size_t n = 0;
  // Branch-free: every pair is written at slot n, which advances only for a touching one.
  for (std::size_t s = 0; s < np; ++s) {
    const int i = own[s], j = partner[s];
    double dx, dy, dz;
    const double rsq = box.separation(x, y, z, i, j, dx, dy, dz);
    const bool touching = !(rsq >= reach[s]);
    close |= touching & (rsq < guard[s]);
    const double s0 = shear_x[s], s1 = shear_y[s], s2 = shear_z[s];
    bi[n] = i;
    bj[n] = j;
    bk[n] = static_cast<std::int32_t>(s);
    bdx[n] = dx;
    bdy[n] = dy;
    bdz[n] = dz;
    brsq[n] = rsq;
    bmeff[n] = smeff[s];
    bsx[n] = s0;
    bsy[n] = s1;
    bsz[n] = s2;
    shear_x[s] = touching ? s0 : 0.0;  // contact open: the spring is forgotten
    shear_y[s] = touching ? s1 : 0.0;
    shear_z[s] = touching ? s2 : 0.0;
    n += touching;
  }
  too_close = close;
  return n;
}

#ifdef SLIPFORK_X86_DISPATCH
// minimum_image eight lanes at a time: d - l where d > l/2, d + l where d < -l/2, else d
__attribute__((target("avx512f,avx512vl"), always_inline)) inline __m512d image(__m512d d, __m512d l, __m512d half,
                                                                                __m512d nhalf) {
  const __mmask8 above = _mm512_cmp_pd_mask(d, half, _CMP_GT_OQ);
  const __mmask8 below = _mm512_cmp_pd_mask(d, nhalf, _CMP_LT_OQ);
  const __m512d r = _mm512_mask_sub_pd(d, above, d, l);
  return _mm512_mask_add_pd(r, below, d, l);
}

// a[idx] for the eight lanes, where the lanes' rows idx lie in [i0, i0 + 16):
// two loads and a permute instead of a gather (rows come in order, so a
// block of entries spans few rows). Otherwise a gather.
struct RowWindow {
  int i0;
  bool near;
  __m512i rel;
};
__attribute__((target("avx512f,avx512vl"), always_inline)) inline RowWindow row_window(__m256i vi, int i0, int i_last,
                                                                                      int n_all) {
  RowWindow w;
  w.i0 = i0;
  w.near = i_last - i0 < 16 && i0 + 16 <= n_all;
  w.rel = _mm512_cvtepi32_epi64(_mm256_sub_epi32(vi, _mm256_set1_epi32(i0)));
  return w;
}
__attribute__((target("avx512f,avx512vl"), always_inline)) inline __m512d row_load(const double* a, const RowWindow& w,
                                                                                  __m256i vi, __mmask8 live) {
  if (w.near) return _mm512_permutex2var_pd(_mm512_loadu_pd(a + w.i0), w.rel, _mm512_loadu_pd(a + w.i0 + 8));
  return _mm512_mask_i32gather_pd(_mm512_setzero_pd(), live, vi, a, 8);
}

// The positions of particles [0, 8 floor(n / 8)) as rows (x, y, z, 0), eight
// particles per iteration: a transpose in registers and four whole-vector
// stores, where a scalar loop makes four stores per particle. Returns how many
// rows it wrote. Copies only: the same bits.
__attribute__((target("avx512f,avx512vl"))) int positions_to_rows_avx512(int n, const double* x, const double* y,
                                                                        const double* z, double* rows) {
  const __m512d zero = _mm512_setzero_pd();
  const __m512i pick = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);  // (a0 a1 b0 b1 a2 a3 b2 b3)
  const __m512i pick_hi = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
  int q = 0;
  for (; q + 8 <= n; q += 8) {
    const __m512d vx = _mm512_loadu_pd(x + q), vy = _mm512_loadu_pd(y + q), vz = _mm512_loadu_pd(z + q);
    const __m512d xy_even = _mm512_unpacklo_pd(vx, vy);  // x0 y0 x2 y2 x4 y4 x6 y6
    const __m512d xy_odd = _mm512_unpackhi_pd(vx, vy);   // x1 y1 x3 y3 ...
    const __m512d z0_even = _mm512_unpacklo_pd(vz, zero);  // z0 0 z2 0 ...
    const __m512d z0_odd = _mm512_unpackhi_pd(vz, zero);   // z1 0 z3 0 ...
    const __m512d rows02 = _mm512_permutex2var_pd(xy_even, pick, z0_even);     // rows 0, 2
    const __m512d rows46 = _mm512_permutex2var_pd(xy_even, pick_hi, z0_even);  // rows 4, 6
    const __m512d rows13 = _mm512_permutex2var_pd(xy_odd, pick, z0_odd);       // rows 1, 3
    const __m512d rows57 = _mm512_permutex2var_pd(xy_odd, pick_hi, z0_odd);    // rows 5, 7
    double* out = rows + 4 * static_cast<std::size_t>(q);
    _mm512_storeu_pd(out, _mm512_shuffle_f64x2(rows02, rows13, 0x44));       // rows 0, 1
    _mm512_storeu_pd(out + 8, _mm512_shuffle_f64x2(rows02, rows13, 0xEE));   // rows 2, 3
    _mm512_storeu_pd(out + 16, _mm512_shuffle_f64x2(rows46, rows57, 0x44));  // rows 4, 5
    _mm512_storeu_pd(out + 24, _mm512_shuffle_f64x2(rows46, rows57, 0xEE));  // rows 6, 7
  }
  return q;
}

// The same selection eight slots at a time. Compress into a register and
// store the whole vector (a compress straight to memory is slow on Zen 4).
__attribute__((target("avx512f,avx512vl"))) std::size_t select_avx512(const PairTable& t, PeriodicBox box,
                                                                     const Particles& p, ContactBatch& b,
                                                                     bool& too_close) {
  const std::size_t np = t.n;
  const std::int32_t* own = t.own;
  const std::int32_t* partner = t.partner;
  const double* reach = t.reach_sq;
  const double* smeff = t.meff;
  double* __restrict shear_x = t.sx;
  double* __restrict shear_y = t.sy;
  double* __restrict shear_z = t.sz;
  const double* x = p.x.data();
  const double* y = p.y.data();
  const double* z = p.z.data();
  const int n_all = p.total();
  double* pos4 = b.pos4.data();
  const int n_rows8 = positions_to_rows_avx512(n_all, x, y, z, pos4);
  for (int q = n_rows8; q < n_all; ++q) {  // the rest of the rows
    pos4[4 * q] = x[q];
    pos4[4 * q + 1] = y[q];
    pos4[4 * q + 2] = z[q];
    pos4[4 * q + 3] = 0.0;
  }
  std::int32_t *bi = b.i.data(), *bj = b.j.data(), *bk = b.k.data();
  double *bdx = b.dx.data(), *bdy = b.dy.data(), *bdz = b.dz.data();
  double *brsq = b.rsq.data(), *bmeff = b.meff.data();
  double *bsx = b.sx.data(), *bsy = b.sy.data(), *bsz = b.sz.data();
  const __m512d lx = _mm512_set1_pd(box.lx), hx = _mm512_set1_pd(0.5 * box.lx), nhx = _mm512_set1_pd(-(0.5 * box.lx));
  const __m512d ly = _mm512_set1_pd(box.ly), hy = _mm512_set1_pd(0.5 * box.ly), nhy = _mm512_set1_pd(-(0.5 * box.ly));
  const __m512d zero = _mm512_setzero_pd();
  const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  std::size_t n = 0;
  for (std::size_t s = 0; s < np; s += 8) {
    const __mmask8 live = np - s >= 8 ? __mmask8(0xFF) : __mmask8((1u << (np - s)) - 1);
    const __m256i vi = _mm256_maskz_loadu_epi32(live, own + s);
    const __m256i vj = _mm256_maskz_loadu_epi32(live, partner + s);
    const RowWindow w = row_window(vi, own[s], own[std::min(s + 7, np - 1)], n_all);
    __m512d xj, yj, zj;
    if (live == 0xFF) {
      // the partners' (x, y, z, 0) rows, eight loads and a transpose (cheaper than three gathers)
#define both(a)                                                                                            \
  _mm512_insertf64x4(                                                                                      \
      _mm512_castpd256_pd512(_mm256_loadu_pd(pos4 + 4 * static_cast<std::size_t>(partner[s + (a)]))),     \
      _mm256_loadu_pd(pos4 + 4 * static_cast<std::size_t>(partner[s + (a) + 4])), 1)
      const __m512d a0 = both(0), a1 = both(1), a2 = both(2), a3 = both(3);
#undef both
      const __m512d t0 = _mm512_unpacklo_pd(a0, a1), t1 = _mm512_unpackhi_pd(a0, a1);
      const __m512d t2 = _mm512_unpacklo_pd(a2, a3), t3 = _mm512_unpackhi_pd(a2, a3);
      const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13), hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
      xj = _mm512_permutex2var_pd(t0, lo, t2);
      yj = _mm512_permutex2var_pd(t1, lo, t3);
      zj = _mm512_permutex2var_pd(t0, hi, t2);
    } else {
      xj = _mm512_mask_i32gather_pd(zero, live, vj, x, 8);
      yj = _mm512_mask_i32gather_pd(zero, live, vj, y, 8);
      zj = _mm512_mask_i32gather_pd(zero, live, vj, z, 8);
    }
    const __m512d dx = image(_mm512_sub_pd(row_load(x, w, vi, live), xj), lx, hx, nhx);
    const __m512d dy = image(_mm512_sub_pd(row_load(y, w, vi, live), yj), ly, hy, nhy);
    const __m512d dz = _mm512_sub_pd(row_load(z, w, vi, live), zj);
    const __m512d rsq =
        _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
    const __mmask8 touching = _mm512_mask_cmp_pd_mask(live, rsq, _mm512_maskz_loadu_pd(live, reach + s), _CMP_NGE_UQ);
    const __m512d s0 = _mm512_maskz_loadu_pd(live, shear_x + s);
    const __m512d s1 = _mm512_maskz_loadu_pd(live, shear_y + s);
    const __m512d s2 = _mm512_maskz_loadu_pd(live, shear_z + s);
    const __mmask8 open = live & static_cast<__mmask8>(~touching);
    _mm512_mask_storeu_pd(shear_x + s, open, zero);  // contact open: the spring is forgotten
    _mm512_mask_storeu_pd(shear_y + s, open, zero);
    _mm512_mask_storeu_pd(shear_z + s, open, zero);
    const __m256i vk = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(s)), iota);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(bi + n), _mm256_maskz_compress_epi32(touching, vi));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(bj + n), _mm256_maskz_compress_epi32(touching, vj));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(bk + n), _mm256_maskz_compress_epi32(touching, vk));
    _mm512_storeu_pd(bdx + n, _mm512_maskz_compress_pd(touching, dx));
    _mm512_storeu_pd(bdy + n, _mm512_maskz_compress_pd(touching, dy));
    _mm512_storeu_pd(bdz + n, _mm512_maskz_compress_pd(touching, dz));
    _mm512_storeu_pd(brsq + n, _mm512_maskz_compress_pd(touching, rsq));
    _mm512_storeu_pd(bmeff + n, _mm512_maskz_compress_pd(touching, _mm512_maskz_loadu_pd(live, smeff + s)));
    _mm512_storeu_pd(bsx + n, _mm512_maskz_compress_pd(touching, s0));
    _mm512_storeu_pd(bsy + n, _mm512_maskz_compress_pd(touching, s1));
    _mm512_storeu_pd(bsz + n, _mm512_maskz_compress_pd(touching, s2));
    n += static_cast<std::size_t>(__builtin_popcount(touching));
  }
  too_close = false;  // the AVX-512 law checks the guard
  return n;
}

// The AVX-512 kernels where kernel_isa() says so; otherwise the portable
// ones (which give the same bits), compiled for AVX2 or baseline x86-64.
bool use_avx512() { return kernel_isa() == Isa::Avx512; }
#endif

}  // namespace

std::size_t select_contacts(const PairTable& t, PeriodicBox box, const Particles& p, ContactBatch& b,
                            bool& too_close) {
#ifdef SLIPFORK_X86_DISPATCH
  if (use_avx512()) return select_avx512(t, box, p, b, too_close);
#endif
  return select_portable(t, box, p, b, too_close);
}

namespace {

SLIPFORK_KERNEL_BODY void evaluate_portable_body(const ContactParams& law_in, double dt, std::size_t n, ContactBatch& b,
                                                 const Particles& p) {
  const ContactParams law = law_in;  // a local copy: the stores below cannot alias it
  const std::int32_t* __restrict bi = b.i.data();
  const std::int32_t* __restrict bj = b.j.data();
  const double* __restrict dx = b.dx.data();
  const double* __restrict dy = b.dy.data();
  const double* __restrict dz = b.dz.data();
  const double* __restrict rsq = b.rsq.data();
  const double* __restrict meff = b.meff.data();
  double* __restrict sx = b.sx.data();
  double* __restrict sy = b.sy.data();
  double* __restrict sz = b.sz.data();
  double* __restrict fi8 = b.fi8.data();
  double* __restrict fj8 = b.fj8.data();
  const double* __restrict vx = p.vx.data();
  const double* __restrict vy = p.vy.data();
  const double* __restrict vz = p.vz.data();
  const double* __restrict wx = p.wx.data();
  const double* __restrict wy = p.wy.data();
  const double* __restrict wz = p.wz.data();
  const double* __restrict rad = p.radius.data();
  // The arrays are distinct; GCC gives up its alias checks past ten arrays.
#pragma GCC ivdep
  for (std::size_t m = 0; m < n; ++m) {
    const int i = bi[m], j = bj[m];
    double s0 = sx[m], s1 = sy[m], s2 = sz[m];
    const double ri = rad[i], rj = rad[j];
    const ContactResult c =
        evaluate_contact(law, dt, dx[m], dy[m], dz[m], rsq[m], ri, rj, meff[m], vx[i] - vx[j], vy[i] - vy[j],
                         vz[i] - vz[j], wx[i], wy[i], wz[i], wx[j], wy[j], wz[j], s0, s1, s2);
    sx[m] = s0;
    sy[m] = s1;
    sz[m] = s2;
    double* oi = fi8 + 8 * m;
    double* oj = fj8 + 8 * m;
    oi[0] = oj[0] = c.fx;
    oi[1] = oj[1] = c.fy;
    oi[2] = oj[2] = c.fz;
    oi[3] = -(ri * c.tx);
    oi[4] = -(ri * c.ty);
    oi[5] = -(ri * c.tz);
    oj[3] = rj * c.tx;
    oj[4] = rj * c.ty;
    oj[5] = rj * c.tz;
    oi[6] = oi[7] = oj[6] = oj[7] = 0.0;
  }
}
SLIPFORK_ISA_DISPATCH(void, evaluate_portable,
                      (const ContactParams& law, double dt, std::size_t n, ContactBatch& b, const Particles& p),
                      (law, dt, n, b, p))

#ifdef SLIPFORK_X86_DISPATCH

// Rows r[0..7] of an 8 x 8 block to its columns.
SLIPFORK_AVX512 void transpose8(__m512d r[8]) {
  __m512d t[8];
  for (int a = 0; a < 4; ++a) {
    t[2 * a] = _mm512_unpacklo_pd(r[2 * a], r[2 * a + 1]);      // r0[0] r1[0] r0[2] r1[2] ...
    t[2 * a + 1] = _mm512_unpackhi_pd(r[2 * a], r[2 * a + 1]);  // r0[1] r1[1] r0[3] r1[3] ...
  }
  __m512d u[8];
  // pairs of rows (0,2), (1,3), (4,6), (5,7): 128-bit lanes
  const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
  const __m512i hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  u[0] = _mm512_permutex2var_pd(t[0], lo, t[2]);
  u[1] = _mm512_permutex2var_pd(t[1], lo, t[3]);
  u[2] = _mm512_permutex2var_pd(t[0], hi, t[2]);
  u[3] = _mm512_permutex2var_pd(t[1], hi, t[3]);
  u[4] = _mm512_permutex2var_pd(t[4], lo, t[6]);
  u[5] = _mm512_permutex2var_pd(t[5], lo, t[7]);
  u[6] = _mm512_permutex2var_pd(t[4], hi, t[6]);
  u[7] = _mm512_permutex2var_pd(t[5], hi, t[7]);
  const __m512i lo2 = _mm512_setr_epi64(0, 1, 2, 3, 8, 9, 10, 11);
  const __m512i hi2 = _mm512_setr_epi64(4, 5, 6, 7, 12, 13, 14, 15);
  r[0] = _mm512_permutex2var_pd(u[0], lo2, u[4]);
  r[1] = _mm512_permutex2var_pd(u[1], lo2, u[5]);
  r[2] = _mm512_permutex2var_pd(u[2], lo2, u[6]);
  r[3] = _mm512_permutex2var_pd(u[3], lo2, u[7]);
  r[4] = _mm512_permutex2var_pd(u[0], hi2, u[4]);
  r[5] = _mm512_permutex2var_pd(u[1], hi2, u[5]);
  r[6] = _mm512_permutex2var_pd(u[2], hi2, u[6]);
  r[7] = _mm512_permutex2var_pd(u[3], hi2, u[7]);
}

// evaluate_contact eight contacts at a time, operation for operation (the
// same IEEE operations in the same order, so the same bits as the portable path).
__attribute__((target("avx512f,avx512vl,avx512dq"))) bool evaluate_avx512(const ContactParams& law, double dt,
                                                                         std::size_t n, ContactBatch& b,
                                                                         const Particles& p, double* shear_x,
                                                                         double* shear_y, double* shear_z) {
  const std::int32_t* bi = b.i.data();
  const std::int32_t* bj = b.j.data();
  const std::int32_t* bk = b.k.data();
  const double* vx = p.vx.data();
  const double* vy = p.vy.data();
  const double* vz = p.vz.data();
  const double* wx = p.wx.data();
  const double* wy = p.wy.data();
  const double* wz = p.wz.data();
  const double* rad = p.radius.data();
  const int n_all = p.total();
  double* F = b.force8.data();
  alignas(64) double scratch[8];
  __m512d acc = _mm512_setzero_pd();
  int prev_i = -1;  // the row of the previous entry
  const __m512d guard = _mm512_set1_pd(b.guard_sq);
  __mmask8 close = 0;
  const avx512::LawConstants constants = avx512::law_constants(law, dt);
  const __m512d zero = constants.zero, sign = constants.sign;
  for (std::size_t m = 0; m < n; m += 8) {
    const __mmask8 live = n - m >= 8 ? __mmask8(0xFF) : __mmask8((1u << (n - m)) - 1);
    const __m256i vi = _mm256_maskz_loadu_epi32(live, bi + m);
    const __m256i vj = _mm256_maskz_loadu_epi32(live, bj + m);
#define gather(a, idx) _mm512_mask_i32gather_pd(zero, live, idx, a, 8)
    const RowWindow w = row_window(vi, bi[m], bi[std::min(m + 7, n - 1)], n_all);
#define rows(a) row_load(a, w, vi, live)
    const __m512d delx = _mm512_maskz_loadu_pd(live, b.dx.data() + m);
    const __m512d dely = _mm512_maskz_loadu_pd(live, b.dy.data() + m);
    const __m512d delz = _mm512_maskz_loadu_pd(live, b.dz.data() + m);
    const __m512d rsq = _mm512_maskz_loadu_pd(live, b.rsq.data() + m);
    const __m512d meff = _mm512_maskz_loadu_pd(live, b.meff.data() + m);
    __m512d shear0 = _mm512_maskz_loadu_pd(live, b.sx.data() + m);
    __m512d shear1 = _mm512_maskz_loadu_pd(live, b.sy.data() + m);
    __m512d shear2 = _mm512_maskz_loadu_pd(live, b.sz.data() + m);
    const __m512d radi = rows(rad), radj = gather(rad, vj);
    const __m512d vr1 = _mm512_sub_pd(rows(vx), gather(vx, vj));
    const __m512d vr2 = _mm512_sub_pd(rows(vy), gather(vy, vj));
    const __m512d vr3 = _mm512_sub_pd(rows(vz), gather(vz, vj));
    const __m512d wi1 = rows(wx), wi2 = rows(wy), wi3 = rows(wz);
    const __m512d wj1 = gather(wx, vj), wj2 = gather(wy, vj), wj3 = gather(wz, vj);

    const avx512::Law8 c = avx512::contact_law8(constants, delx, dely, delz, avx512::distance(rsq), radi, radj, meff, vr1, vr2, vr3, wi1, wi2,
                                                wi3, wj1, wj2, wj3, shear0, shear1, shear2);
    // the overlap guard, guard_sq radsum radsum as the portable selection has it
    close |= _mm512_mask_cmp_pd_mask(live, rsq, _mm512_mul_pd(_mm512_mul_pd(guard, c.radsum), c.radsum), _CMP_LT_OQ);
    const __m512d fx = c.fx, fy = c.fy, fz = c.fz, tx = c.tx, ty = c.ty, tz = c.tz;

#undef gather
#undef rows
    {  // the springs back to their list slots (distinct slots, so one scatter each)
      const __m256i vk = _mm256_maskz_loadu_epi32(live, bk + m);
      _mm512_mask_i32scatter_pd(shear_x, live, vk, shear0, 8);
      _mm512_mask_i32scatter_pd(shear_y, live, vk, shear1, 8);
      _mm512_mask_i32scatter_pd(shear_z, live, vk, shear2, 8);
    }

    // the rows of fi8 and fj8: columns fx fy fz (-)r t 0 0, transposed
    __m512d oi[8] = {fx, fy, fz,
                     _mm512_xor_pd(_mm512_mul_pd(radi, tx), sign),
                     _mm512_xor_pd(_mm512_mul_pd(radi, ty), sign),
                     _mm512_xor_pd(_mm512_mul_pd(radi, tz), sign), zero, zero};
    __m512d oj[8] = {fx, fy, fz, _mm512_mul_pd(radj, tx), _mm512_mul_pd(radj, ty), _mm512_mul_pd(radj, tz), zero, zero};
    transpose8(oi);
    transpose8(oj);
    // The row sums, entry by entry in list order: the running sum restarts
    // from 0 at a row's first entry and is added into the row's particle at
    // its last; other entries store into a scratch row, so no branch and no
    // store that a later load of F[i] must wait for.
    const std::size_t count = std::min<std::size_t>(8, n - m);
    // Row flags for the block, as masks, not branches (rows end
    // unpredictably): same_row, entry q in the row of entry q - 1 (the
    // previous block's last entry for q = 0); row_end, entry q is its row's
    // last (bi has room past n, and an entry at n ends every row).
    const __m256i prev = _mm256_alignr_epi32(vi, _mm256_set1_epi32(prev_i), 7);
    const unsigned same_row = _mm256_cmpeq_epi32_mask(vi, prev);
    const unsigned row_end = _mm256_cmpneq_epi32_mask(vi, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(bi + m + 1))) |
                             (n - m <= 8 ? 1u << (n - m - 1) : 0u);
    prev_i = bi[m + count - 1];
    for (std::size_t q = 0; q < count; ++q) {
      const std::size_t e = m + q;
      const int i = bi[e], j = bj[e];
      // keep the running sum within a row; store it at the row's last entry
      const __mmask8 keep = static_cast<__mmask8>(-static_cast<int>((same_row >> q) & 1u));
      const std::uintptr_t last = -static_cast<std::uintptr_t>((row_end >> q) & 1u);  // all ones at the row's end
      acc = _mm512_add_pd(_mm512_maskz_mov_pd(keep, acc), oi[q]);
      double* fj = F + 8 * static_cast<std::size_t>(j);
      _mm512_storeu_pd(fj, _mm512_sub_pd(_mm512_loadu_pd(fj), oj[q]));
      double* fi = F + 8 * static_cast<std::size_t>(i);
      double* dst = reinterpret_cast<double*>((reinterpret_cast<std::uintptr_t>(fi) & last) |
                                              (reinterpret_cast<std::uintptr_t>(scratch) & ~last));
      _mm512_storeu_pd(dst, _mm512_add_pd(_mm512_loadu_pd(fi), acc));
    }
  }
  return close != 0;
}

#endif

}  // namespace

void evaluate_contacts(const ContactParams& law, double dt, std::size_t n, ContactBatch& b, const Particles& p,
                       double* shear_x, double* shear_y, double* shear_z, bool& too_close) {
#ifdef SLIPFORK_X86_DISPATCH
  if (use_avx512()) {
    too_close |= evaluate_avx512(law, dt, n, b, p, shear_x, shear_y, shear_z);
    return;
  }
#endif
  evaluate_portable(law, dt, n, b, p);
  const std::int32_t* bk = b.k.data();
  for (std::size_t m = 0; m < n; ++m) {
    const int k = bk[m];
    shear_x[k] = b.sx[m];
    shear_y[k] = b.sy[m];
    shear_z[k] = b.sz[m];
  }
}

namespace {
// eight doubles as one value; loads and stores through it need only double alignment
typedef double v8d __attribute__((vector_size(64), aligned(8)));
}  // namespace

SLIPFORK_KERNEL_BODY void accumulate_portable_body(std::size_t n, ContactBatch& b) {
  const std::int32_t* __restrict bi = b.i.data();
  const std::int32_t* __restrict bj = b.j.data();
  const v8d* fi8 = reinterpret_cast<const v8d*>(b.fi8.data());
  const v8d* fj8 = reinterpret_cast<const v8d*>(b.fj8.data());
  v8d* F8 = reinterpret_cast<v8d*>(b.force8.data());
  std::size_t m = 0;
  while (m < n) {
    const int i = bi[m];
    v8d acc = {0, 0, 0, 0, 0, 0, 0, 0};
    for (; m < n && bi[m] == i; ++m) {
      acc += fi8[m];
      F8[bj[m]] -= fj8[m];
    }
    F8[i] += acc;
  }
}
SLIPFORK_ISA_DISPATCH(void, accumulate_portable, (std::size_t n, ContactBatch& b), (n, b))

#ifdef SLIPFORK_X86_DISPATCH
namespace {
// The first 8 floor(n / 8) rows of F to the six arrays, zeroing the rows;
// returns how many rows it did. Copies only: the same bits.
__attribute__((target("avx512f,avx512vl,avx512dq"))) int rows_to_columns_avx512(int n, double* F, double* fx,
                                                                                double* fy, double* fz, double* tx,
                                                                                double* ty, double* tz) {
  const __m512d zero = _mm512_setzero_pd();
  int q = 0;
  for (; q + 8 <= n; q += 8) {
    __m512d r[8];
    for (int a = 0; a < 8; ++a) {
      r[a] = _mm512_loadu_pd(F + 8 * (q + a));
      _mm512_storeu_pd(F + 8 * (q + a), zero);
    }
    transpose8(r);
    _mm512_storeu_pd(fx + q, r[0]);
    _mm512_storeu_pd(fy + q, r[1]);
    _mm512_storeu_pd(fz + q, r[2]);
    _mm512_storeu_pd(tx + q, r[3]);
    _mm512_storeu_pd(ty + q, r[4]);
    _mm512_storeu_pd(tz + q, r[5]);
  }
  return q;
}
}  // namespace
#endif

void accumulate_contacts(std::size_t n, ContactBatch& b, Particles& p) {
  // Row by row in list order, each component its own sum: the same sums as
  // a plain pair loop (partners first, in row order; the row's own sum last).
  const int n_all = p.total();
  double* __restrict F = b.force8.data();
#ifdef SLIPFORK_X86_DISPATCH
  if (!use_avx512())  // the AVX-512 law summed its contacts already
#endif
    accumulate_portable(n, b);
  double* __restrict fx = p.fx.data();
  double* __restrict fy = p.fy.data();
  double* __restrict fz = p.fz.data();
  double* __restrict tx = p.tx.data();
  double* __restrict ty = p.ty.data();
  double* __restrict tz = p.tz.data();
  int q = 0;
#ifdef SLIPFORK_X86_DISPATCH
  if (use_avx512()) q = rows_to_columns_avx512(n_all, F, fx, fy, fz, tx, ty, tz);
#endif
  for (; q < n_all; ++q) {
    fx[q] = F[8 * q];
    fy[q] = F[8 * q + 1];
    fz[q] = F[8 * q + 2];
    tx[q] = F[8 * q + 3];
    ty[q] = F[8 * q + 4];
    tz[q] = F[8 * q + 5];
    for (int c = 0; c < 8; ++c) F[8 * q + c] = 0.0;  // ready for the next evaluation
  }
}

}  // namespace slipfork
