// Which instruction set the hot kernels run: every kernel with more than one
// compilation (AVX-512, AVX2, baseline x86-64) gives the same bits (IEEE
// operations lane by lane, no FMA, the same sum order), so a host's choice
// never shows in a result. The choice is made here once, not by the loader,
// so that tests can run every variant on one host (SLIPFORK_ISA).
#pragma once

namespace slipfork {

enum class Isa { Baseline, Avx2, Avx512 };

// The best the host has (AVX-512 F/VL/DQ, then AVX2, then baseline), or a
// lower one named by the environment: SLIPFORK_ISA=avx512|avx2|baseline
// (SLIPFORK_NO_AVX512 set means at most avx2). Read once per process.
Isa kernel_isa();
const char* isa_name(Isa isa);

}  // namespace slipfork

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SLIPFORK_X86_VARIANTS 1
#define SLIPFORK_TARGET_AVX512 __attribute__((target("avx512f,avx512vl,avx512dq")))
#define SLIPFORK_TARGET_AVX2 __attribute__((target("avx2")))
// Defines `RET NAME PARAMS`, which runs the always-inline NAME##_body ARGS
// compiled for the kernel_isa() of this process.
#define SLIPFORK_ISA_DISPATCH(RET, NAME, PARAMS, ARGS)                   \
  SLIPFORK_TARGET_AVX512 RET NAME##_avx512 PARAMS { return NAME##_body ARGS; } \
  SLIPFORK_TARGET_AVX2 RET NAME##_avx2 PARAMS { return NAME##_body ARGS; }     \
  RET NAME##_baseline PARAMS { return NAME##_body ARGS; }                     \
  RET NAME PARAMS {                                                           \
    switch (::slipfork::kernel_isa()) {                                       \
      case ::slipfork::Isa::Avx512: return NAME##_avx512 ARGS;                \
      case ::slipfork::Isa::Avx2: return NAME##_avx2 ARGS;                    \
      default: return NAME##_baseline ARGS;                                   \
    }                                                                         \
  }
#else
#define SLIPFORK_ISA_DISPATCH(RET, NAME, PARAMS, ARGS) \
  RET NAME PARAMS { return NAME##_body ARGS; }
#endif
#define SLIPFORK_KERNEL_BODY __attribute__((always_inline)) inline
