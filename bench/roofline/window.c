// How many floating-point operations waiting on one result this core holds while it runs on.
// Each iteration takes an independent input through 5 dependent square roots (about 100
// cycles), then N multiplies that read the roots' result (they wait) or a constant (they do
// not). Iterations overlap while the core holds their waiting multiplies: an iteration then
// costs the roots' throughput; where it holds them no more, the roots' latency shows.
// 512-bit store and load throughput beside it, in cycles at the clock given (clock.c).
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
#define KEEP(x) __asm__ volatile("" : "+v"(x))
static __m512d in[64];
static __attribute__((aligned(64))) double lines[16 * 8];
#define ROOTS5(x) x = _mm512_sqrt_pd(x); x = _mm512_sqrt_pd(x); x = _mm512_sqrt_pd(x); x = _mm512_sqrt_pd(x); x = _mm512_sqrt_pd(x);
// distinct constants, so that the compiler cannot fold the N multiplies into one
#define WINDOW(N, WAIT)                                                                               \
  static double window_##N##_##WAIT(long n) {                                                       \
    const __m512d c = _mm512_set1_pd(1.0000001);                                                    \
    double t = now();                                                                               \
    for (long i = 0; i < n; ++i) {                                                                  \
      __m512d a = in[i & 63];                                                                       \
      ROOTS5(a)                                                                                     \
      const __m512d v = WAIT ? a : c;                                                               \
      _Pragma("GCC unroll 1024") for (int j = 0; j < N; ++j) {                                      \
        __m512d w = _mm512_mul_pd(v, _mm512_set1_pd(1.0 + 1e-9 * j));                               \
        KEEP(w);                                                                                    \
      }                                                                                             \
      KEEP(a);                                                                                      \
    }                                                                                               \
    return (now() - t) / n;                                                                         \
  }
#define BOTH(N) WINDOW(N, 1) WINDOW(N, 0)
BOTH(0) BOTH(16) BOTH(24) BOTH(32) BOTH(48) BOTH(64) BOTH(96) BOTH(128)
static double stores(long n) {
  __m512d v = _mm512_set1_pd(1.0);
  double t = now();
  for (long i = 0; i < n; ++i) {
    KEEP(v);
    for (int j = 0; j < 16; ++j) _mm512_store_pd(lines + 8 * j, v);
    __asm__ volatile("" ::: "memory");
  }
  return (now() - t) / (n * 16.0);
}
static double loads(long n) {
  double t = now();
  for (long i = 0; i < n; ++i) {
    __m512d a0 = _mm512_load_pd(lines), a1 = _mm512_load_pd(lines + 8), a2 = _mm512_load_pd(lines + 16),
            a3 = _mm512_load_pd(lines + 24), a4 = _mm512_load_pd(lines + 32), a5 = _mm512_load_pd(lines + 40),
            a6 = _mm512_load_pd(lines + 48), a7 = _mm512_load_pd(lines + 56);
    KEEP(a0); KEEP(a1); KEEP(a2); KEEP(a3); KEEP(a4); KEEP(a5); KEEP(a6); KEEP(a7);
    __asm__ volatile("" ::: "memory");
  }
  return (now() - t) / (n * 8.0);
}
int main(int argc, char** argv) {
  const double c = (argc > 1 ? atof(argv[1]) : 3.24) * 1e9;
  for (int i = 0; i < 64; ++i) in[i] = _mm512_set1_pd(2.0 + i);
  const long n = 4000000;
  printf("window_multiplies cycles_waiting cycles_not_waiting (per iteration: 5 dependent roots, then N multiplies)\n");
#define ROW(N) printf("window %d %.1f %.1f\n", N, window_##N##_1(n) * c, window_##N##_0(n) * c);
  ROW(0) ROW(16) ROW(24) ROW(32) ROW(48) ROW(64) ROW(96) ROW(128)
  printf("vmovapd_zmm_store %.2f\n", stores(50000000) * c);
  printf("vmovapd_zmm_load %.2f\n", loads(50000000) * c);
  return 0;
}
