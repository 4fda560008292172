// Reciprocal throughput and latency of 512-bit double operations on this core, in cycles at
// the clock measured by clock.c (a chain of dependent adds): 12 independent chains of each
// operation (enough to hide its latency), then one dependent chain.
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
#define N 20000000L
#define KEEP(x) __asm__ volatile("" : "+v"(x))
#define CHAINS(NAME, EXPR) \
  static double thr_##NAME(void) { \
    __m512d a0 = _mm512_set1_pd(1.0), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0, a8 = a0, a9 = a0, a10 = a0, a11 = a0; \
    const __m512d b = _mm512_set1_pd(1.0000001); double t = now(); \
    for (long i = 0; i < N; ++i) { \
      a0 = EXPR(a0); a1 = EXPR(a1); a2 = EXPR(a2); a3 = EXPR(a3); a4 = EXPR(a4); a5 = EXPR(a5); \
      a6 = EXPR(a6); a7 = EXPR(a7); a8 = EXPR(a8); a9 = EXPR(a9); a10 = EXPR(a10); a11 = EXPR(a11); \
      KEEP(a0); KEEP(a1); KEEP(a2); KEEP(a3); KEEP(a4); KEEP(a5); KEEP(a6); KEEP(a7); KEEP(a8); KEEP(a9); KEEP(a10); KEEP(a11); } \
    t = now() - t; __m512d s = _mm512_add_pd(_mm512_add_pd(a0, a5), a11); if (_mm512_reduce_add_pd(s) == 42) puts(""); \
    (void)b; return t / (N * 12.0); } \
  static double lat_##NAME(void) { \
    __m512d a0 = _mm512_set1_pd(1.0); const __m512d b = _mm512_set1_pd(1.0000001); double t = now(); \
    for (long i = 0; i < N; ++i) { a0 = EXPR(a0); KEEP(a0); } \
    t = now() - t; (void)b; if (_mm512_reduce_add_pd(a0) == 42) puts(""); return t / N; }
#define MUL(x) _mm512_mul_pd(x, b)
#define ADD(x) _mm512_add_pd(x, b)
#define DIV(x) _mm512_div_pd(b, x)
#define SQRT(x) _mm512_sqrt_pd(x)
CHAINS(mul, MUL) CHAINS(add, ADD) CHAINS(div, DIV) CHAINS(sqrt, SQRT)
// 8 multiply chains beside 8 add chains (more than their latencies need): 0.25 cycles an
// operation where the two issue on pipes of their own (4 a cycle in all), 0.5 where they share two
static double thr_mixed(void) {
  __m512d a0 = _mm512_set1_pd(1.0), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0, a6 = a0, a7 = a0;
  __m512d m0 = a0, m1 = a0, m2 = a0, m3 = a0, m4 = a0, m5 = a0, m6 = a0, m7 = a0;
  const __m512d b = _mm512_set1_pd(1.0000001);
  double t = now();
  for (long i = 0; i < N; ++i) {
    a0 = ADD(a0); a1 = ADD(a1); a2 = ADD(a2); a3 = ADD(a3); a4 = ADD(a4); a5 = ADD(a5); a6 = ADD(a6); a7 = ADD(a7);
    m0 = MUL(m0); m1 = MUL(m1); m2 = MUL(m2); m3 = MUL(m3); m4 = MUL(m4); m5 = MUL(m5); m6 = MUL(m6); m7 = MUL(m7);
    KEEP(a0); KEEP(a1); KEEP(a2); KEEP(a3); KEEP(a4); KEEP(a5); KEEP(a6); KEEP(a7);
    KEEP(m0); KEEP(m1); KEEP(m2); KEEP(m3); KEEP(m4); KEEP(m5); KEEP(m6); KEEP(m7);
  }
  t = now() - t;
  __m512d s = _mm512_add_pd(_mm512_add_pd(a0, m7), a7);
  if (_mm512_reduce_add_pd(s) == 42) puts("");
  return t / (N * 16.0);
}
static double table[4096];
// 8 doubles gathered by 32-bit indices, the indices a function of the last result (a chain), or not
#define GATHER(x) ({ __asm__ volatile("" : "+v"(idx)); _mm512_add_pd(x, _mm512_i32gather_pd(idx, table, 8)); })
static __m256i idx;
CHAINS(gather, GATHER)
int main(int argc, char** argv) {
  const double ghz = argc > 1 ? atof(argv[1]) : 3.24, c = ghz * 1e9;
  printf("op reciprocal_throughput_cycles latency_cycles (at %.3f GHz)\n", ghz);
  printf("vmulpd_zmm %.2f %.2f\n", thr_mul() * c, lat_mul() * c);
  printf("vaddpd_zmm %.2f %.2f\n", thr_add() * c, lat_add() * c);
  printf("vdivpd_zmm %.2f %.2f\n", thr_div() * c, lat_div() * c);
  printf("vsqrtpd_zmm %.2f %.2f\n", thr_sqrt() * c, lat_sqrt() * c);
  printf("vmulpd+vaddpd_zmm_side_by_side %.2f\n", thr_mixed() * c);
  for (int k = 0; k < 4096; ++k) table[k] = 1e-9 * k;
  idx = _mm256_setr_epi32(3, 517, 1030, 1544, 2061, 2570, 3089, 3600);
  printf("vgatherdpd_zmm+vaddpd %.2f %.2f\n", thr_gather() * c, lat_gather() * c);
  return 0;
}
