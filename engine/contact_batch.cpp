#include "engine/contact_batch.hpp"

namespace slipfork {

void ContactBatch::reserve(std::size_t n) {
  if (capacity() >= n) return;
  for (auto* v : {&i, &j, &k}) v->resize(n);
  for (auto* v : {&dx, &dy, &dz, &rsq, &ri, &rj, &meff, &vrx, &vry, &vrz, &wix, &wiy, &wiz, &wjx, &wjy, &wjz,
                  &sx, &sy, &sz, &fx, &fy, &fz, &tx, &ty, &tz})
    v->resize(n);
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void evaluate_contacts(const ContactParams& law_in, double dt, std::size_t n, ContactBatch& b) {
  const ContactParams law = law_in;  // a local copy: the stores below cannot alias it
  double* __restrict sx = b.sx.data();
  double* __restrict sy = b.sy.data();
  double* __restrict sz = b.sz.data();
  double* __restrict fx = b.fx.data();
  double* __restrict fy = b.fy.data();
  double* __restrict fz = b.fz.data();
  double* __restrict tx = b.tx.data();
  double* __restrict ty = b.ty.data();
  double* __restrict tz = b.tz.data();
  const double* __restrict dx = b.dx.data();
  const double* __restrict dy = b.dy.data();
  const double* __restrict dz = b.dz.data();
  const double* __restrict rsq = b.rsq.data();
  const double* __restrict ri = b.ri.data();
  const double* __restrict rj = b.rj.data();
  const double* __restrict meff = b.meff.data();
  const double* __restrict vrx = b.vrx.data();
  const double* __restrict vry = b.vry.data();
  const double* __restrict vrz = b.vrz.data();
  const double* __restrict wix = b.wix.data();
  const double* __restrict wiy = b.wiy.data();
  const double* __restrict wiz = b.wiz.data();
  const double* __restrict wjx = b.wjx.data();
  const double* __restrict wjy = b.wjy.data();
  const double* __restrict wjz = b.wjz.data();
  // The arrays are distinct; GCC gives up its alias checks past ten arrays.
#pragma GCC ivdep
  for (std::size_t m = 0; m < n; ++m) {
    double s0 = sx[m], s1 = sy[m], s2 = sz[m];
    const ContactResult c = evaluate_contact(law, dt, dx[m], dy[m], dz[m], rsq[m], ri[m], rj[m], meff[m], vrx[m],
                                             vry[m], vrz[m], wix[m], wiy[m], wiz[m], wjx[m], wjy[m], wjz[m], s0, s1, s2);
    sx[m] = s0;
    sy[m] = s1;
    sz[m] = s2;
    fx[m] = c.fx;
    fy[m] = c.fy;
    fz[m] = c.fz;
    tx[m] = c.tx;
    ty[m] = c.ty;
    tz[m] = c.tz;
  }
}

}  // namespace slipfork
