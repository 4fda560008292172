#include "engine/contact_batch.hpp"

namespace slipfork {

void ContactBatch::reserve(std::size_t n) {
  if (capacity() >= n) return;
  for (auto* v : {&i, &j, &k}) v->resize(n);
  for (auto* v : {&dx, &dy, &dz, &rsq, &sx, &sy, &sz, &fx, &fy, &fz, &tx, &ty, &tz}) v->resize(n);
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void evaluate_contacts(const ContactParams& law_in, double dt, std::size_t n, ContactBatch& b, const Particles& p,
                       const double* shear_x, const double* shear_y, const double* shear_z) {
  const ContactParams law = law_in;  // a local copy: the stores below cannot alias it
  const std::int32_t* __restrict bi = b.i.data();
  const std::int32_t* __restrict bj = b.j.data();
  const std::int32_t* __restrict bk = b.k.data();
  const double* __restrict dx = b.dx.data();
  const double* __restrict dy = b.dy.data();
  const double* __restrict dz = b.dz.data();
  const double* __restrict rsq = b.rsq.data();
  double* __restrict sx = b.sx.data();
  double* __restrict sy = b.sy.data();
  double* __restrict sz = b.sz.data();
  double* __restrict fx = b.fx.data();
  double* __restrict fy = b.fy.data();
  double* __restrict fz = b.fz.data();
  double* __restrict tx = b.tx.data();
  double* __restrict ty = b.ty.data();
  double* __restrict tz = b.tz.data();
  const double* __restrict vx = p.vx.data();
  const double* __restrict vy = p.vy.data();
  const double* __restrict vz = p.vz.data();
  const double* __restrict wx = p.wx.data();
  const double* __restrict wy = p.wy.data();
  const double* __restrict wz = p.wz.data();
  const double* __restrict rad = p.radius.data();
  const double* __restrict cim = p.contact_inv_mass.data();
  // The arrays are distinct; GCC gives up its alias checks past ten arrays.
#pragma GCC ivdep
  for (std::size_t m = 0; m < n; ++m) {
    const int i = bi[m], j = bj[m], k = bk[m];
    double s0 = shear_x[k], s1 = shear_y[k], s2 = shear_z[k];
    const ContactResult c =
        evaluate_contact(law, dt, dx[m], dy[m], dz[m], rsq[m], rad[i], rad[j], 1.0 / (cim[i] + cim[j]),
                         vx[i] - vx[j], vy[i] - vy[j], vz[i] - vz[j], wx[i], wy[i], wz[i], wx[j], wy[j], wz[j], s0, s1, s2);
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
