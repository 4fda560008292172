// The contact law (evaluate_contact) on eight pairs or eight lanes at once in
// AVX-512, operation for operation: the same IEEE operations in the same
// order, so the same bits as the portable law. Shared by the solo engine's
// kernel (eight pairs) and the batched engine's (one pair in eight lanes).
#pragma once
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SLIPFORK_HAVE_AVX512_LAW 1
#include <immintrin.h>
// GCC 12 warns about its own _mm512_undefined_pd inside the intrinsics
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "engine/contact_law.hpp"

#define SLIPFORK_AVX512 __attribute__((target("avx512f,avx512vl,avx512dq"), always_inline)) inline

namespace slipfork::avx512 {

struct LawConstants {
  __m512d kn, kt, gn, gt, mu, vdt, zero, sign;
};
SLIPFORK_AVX512 LawConstants law_constants(const ContactParams& law, double dt) {
  return {_mm512_set1_pd(law.kn), _mm512_set1_pd(law.kt), _mm512_set1_pd(law.gamma_n), _mm512_set1_pd(law.gamma_t),
          _mm512_set1_pd(law.mu), _mm512_set1_pd(dt),     _mm512_setzero_pd(),         _mm512_set1_pd(-0.0)};
}

// What evaluate_contact returns, and r_i + r_j (the guard's measure).
struct Law8 {
  __m512d radsum, fx, fy, fz, tx, ty, tz;
};

// r = sqrt(rsq) and rinv = 1 / r, as distance() gives them.
struct Distance {
  __m512d r, rinv;
};
SLIPFORK_AVX512 Distance distance(__m512d rsq) {
  const __m512d r = _mm512_sqrt_pd(rsq);
  return {r, _mm512_div_pd(_mm512_set1_pd(1.0), r)};
}

// What depends on the pair alone, where the caller has it once for all
// lanes (one pair in every lane): r_i + r_j, m_eff gamma_n, m_eff gamma_t and
// m_eff gamma_t / k_t, each the law's own expression.
struct PairConstants {
  __m512d radsum, meff_gn, damp_t, spring_ratio;
};

// The law's first half, what does not read the springs: the tangential
// relative velocity vtr at the contact, the normal force over r (ccel) and
// the Coulomb bound fn = mu |ccel r|. meff is read only without pair.
struct Motion8 {
  __m512d vtr1, vtr2, vtr3, ccel, fn;
};
SLIPFORK_AVX512 Motion8 contact_motion8(const LawConstants& k, __m512d delx, __m512d dely, __m512d delz, Distance d,
                                        __m512d radi, __m512d radj, __m512d meff, __m512d vr1, __m512d vr2,
                                        __m512d vr3, __m512d wi1, __m512d wi2, __m512d wi3, __m512d wj1, __m512d wj2,
                                        __m512d wj3, const PairConstants* pair) {
  const __m512d kn = k.kn, gn = k.gn, mu = k.mu;
  const __m512d r = d.r, rinv = d.rinv;
  const __m512d rsqinv = _mm512_mul_pd(rinv, rinv);
  const __m512d radsum = pair ? pair->radsum : _mm512_add_pd(radi, radj);

  const __m512d vnnr = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(vr1, delx), _mm512_mul_pd(vr2, dely)),
                                     _mm512_mul_pd(vr3, delz));
  const __m512d vn1 = _mm512_mul_pd(_mm512_mul_pd(delx, vnnr), rsqinv);
  const __m512d vn2 = _mm512_mul_pd(_mm512_mul_pd(dely, vnnr), rsqinv);
  const __m512d vn3 = _mm512_mul_pd(_mm512_mul_pd(delz, vnnr), rsqinv);
  const __m512d vt1 = _mm512_sub_pd(vr1, vn1);
  const __m512d vt2 = _mm512_sub_pd(vr2, vn2);
  const __m512d vt3 = _mm512_sub_pd(vr3, vn3);

  const __m512d wr1 = _mm512_mul_pd(_mm512_add_pd(_mm512_mul_pd(radi, wi1), _mm512_mul_pd(radj, wj1)), rinv);
  const __m512d wr2 = _mm512_mul_pd(_mm512_add_pd(_mm512_mul_pd(radi, wi2), _mm512_mul_pd(radj, wj2)), rinv);
  const __m512d wr3 = _mm512_mul_pd(_mm512_add_pd(_mm512_mul_pd(radi, wi3), _mm512_mul_pd(radj, wj3)), rinv);

  const __m512d damp = _mm512_mul_pd(_mm512_mul_pd(pair ? pair->meff_gn : _mm512_mul_pd(meff, gn), vnnr), rsqinv);
  Motion8 m;
  m.ccel = _mm512_sub_pd(_mm512_mul_pd(_mm512_mul_pd(kn, _mm512_sub_pd(radsum, r)), rinv), damp);
  m.vtr1 = _mm512_sub_pd(vt1, _mm512_sub_pd(_mm512_mul_pd(delz, wr2), _mm512_mul_pd(dely, wr3)));
  m.vtr2 = _mm512_sub_pd(vt2, _mm512_sub_pd(_mm512_mul_pd(delx, wr3), _mm512_mul_pd(delz, wr1)));
  m.vtr3 = _mm512_sub_pd(vt3, _mm512_sub_pd(_mm512_mul_pd(dely, wr1), _mm512_mul_pd(delx, wr2)));
  m.fn = _mm512_mul_pd(mu, _mm512_abs_pd(_mm512_mul_pd(m.ccel, r)));
  return m;
}

// The law's second half: the springs (shear, in/out) advanced by vtr and
// capped, and the forces. rinv: 1 / r; meff is read only without pair.
SLIPFORK_AVX512 Law8 contact_springs8(const LawConstants& k, __m512d delx, __m512d dely, __m512d delz, __m512d rinv,
                                      const Motion8& m, __m512d meff, __m512d& shear0, __m512d& shear1,
                                      __m512d& shear2, const PairConstants* pair) {
  const __m512d kt = k.kt, gt = k.gt, vdt = k.vdt, zero = k.zero, sign = k.sign;
  const __m512d rsqinv = _mm512_mul_pd(rinv, rinv);
  const __m512d vtr1 = m.vtr1, vtr2 = m.vtr2, vtr3 = m.vtr3, ccel = m.ccel, fn = m.fn;

  shear0 = _mm512_add_pd(shear0, _mm512_mul_pd(vtr1, vdt));
  shear1 = _mm512_add_pd(shear1, _mm512_mul_pd(vtr2, vdt));
  shear2 = _mm512_add_pd(shear2, _mm512_mul_pd(vtr3, vdt));
  const __m512d shrmag2 = _mm512_add_pd(
      _mm512_add_pd(_mm512_mul_pd(shear0, shear0), _mm512_mul_pd(shear1, shear1)), _mm512_mul_pd(shear2, shear2));
  const __m512d rsht = _mm512_mul_pd(
      _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(shear0, delx), _mm512_mul_pd(shear1, dely)),
                    _mm512_mul_pd(shear2, delz)),
      rsqinv);
  shear0 = _mm512_sub_pd(shear0, _mm512_mul_pd(rsht, delx));
  shear1 = _mm512_sub_pd(shear1, _mm512_mul_pd(rsht, dely));
  shear2 = _mm512_sub_pd(shear2, _mm512_mul_pd(rsht, delz));

  const __m512d damp_t = pair ? pair->damp_t : _mm512_mul_pd(meff, gt);
  __m512d fs1 = _mm512_xor_pd(_mm512_add_pd(_mm512_mul_pd(kt, shear0), _mm512_mul_pd(damp_t, vtr1)), sign);
  __m512d fs2 = _mm512_xor_pd(_mm512_add_pd(_mm512_mul_pd(kt, shear1), _mm512_mul_pd(damp_t, vtr2)), sign);
  __m512d fs3 = _mm512_xor_pd(_mm512_add_pd(_mm512_mul_pd(kt, shear2), _mm512_mul_pd(damp_t, vtr3)), sign);
  const __m512d fs_sq =
      _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(fs1, fs1), _mm512_mul_pd(fs2, fs2)), _mm512_mul_pd(fs3, fs3));
  const __mmask8 capped = _mm512_cmp_pd_mask(fs_sq, _mm512_mul_pd(fn, fn), _CMP_GT_OQ);
  const __mmask8 has_spring = _mm512_cmp_pd_mask(shrmag2, zero, _CMP_NEQ_UQ);
  if (capped) {  // only capped lanes read what follows: skipping it changes no bit
    const __m512d ratio = _mm512_div_pd(fn, _mm512_sqrt_pd(fs_sq));
    const __m512d c = pair ? pair->spring_ratio : _mm512_div_pd(damp_t, kt);
    const __mmask8 rescale = capped & has_spring;
    const __m512d scale = _mm512_maskz_mov_pd(has_spring, ratio);
    const __m512d cv1 = _mm512_mul_pd(c, vtr1), cv2 = _mm512_mul_pd(c, vtr2), cv3 = _mm512_mul_pd(c, vtr3);
    shear0 =
        _mm512_mask_mov_pd(shear0, rescale, _mm512_sub_pd(_mm512_mul_pd(ratio, _mm512_add_pd(shear0, cv1)), cv1));
    shear1 =
        _mm512_mask_mov_pd(shear1, rescale, _mm512_sub_pd(_mm512_mul_pd(ratio, _mm512_add_pd(shear1, cv2)), cv2));
    shear2 =
        _mm512_mask_mov_pd(shear2, rescale, _mm512_sub_pd(_mm512_mul_pd(ratio, _mm512_add_pd(shear2, cv3)), cv3));
    fs1 = _mm512_mask_mul_pd(fs1, capped, fs1, scale);
    fs2 = _mm512_mask_mul_pd(fs2, capped, fs2, scale);
    fs3 = _mm512_mask_mul_pd(fs3, capped, fs3, scale);
  }

  Law8 out;
  out.fx = _mm512_add_pd(_mm512_mul_pd(delx, ccel), fs1);
  out.fy = _mm512_add_pd(_mm512_mul_pd(dely, ccel), fs2);
  out.fz = _mm512_add_pd(_mm512_mul_pd(delz, ccel), fs3);
  out.tx = _mm512_mul_pd(rinv, _mm512_sub_pd(_mm512_mul_pd(dely, fs3), _mm512_mul_pd(delz, fs2)));
  out.ty = _mm512_mul_pd(rinv, _mm512_sub_pd(_mm512_mul_pd(delz, fs1), _mm512_mul_pd(delx, fs3)));
  out.tz = _mm512_mul_pd(rinv, _mm512_sub_pd(_mm512_mul_pd(delx, fs2), _mm512_mul_pd(dely, fs1)));
  return out;
}

// del = x_i - x_j and the distance() of its square, vr = v_i - v_j; shear
// (in/out) the springs. pair: the pair's constants where the caller has
// them, else computed here.
SLIPFORK_AVX512 Law8 contact_law8(const LawConstants& k, __m512d delx, __m512d dely, __m512d delz, Distance d,
                                  __m512d radi, __m512d radj, __m512d meff, __m512d vr1, __m512d vr2, __m512d vr3,
                                  __m512d wi1, __m512d wi2, __m512d wi3, __m512d wj1, __m512d wj2, __m512d wj3,
                                  __m512d& shear0, __m512d& shear1, __m512d& shear2,
                                  const PairConstants* pair = nullptr) {
  const Motion8 m =
      contact_motion8(k, delx, dely, delz, d, radi, radj, meff, vr1, vr2, vr3, wi1, wi2, wi3, wj1, wj2, wj3, pair);
  Law8 out = contact_springs8(k, delx, dely, delz, d.rinv, m, meff, shear0, shear1, shear2, pair);
  out.radsum = pair ? pair->radsum : _mm512_add_pd(radi, radj);
  return out;
}

}  // namespace slipfork::avx512
#endif
