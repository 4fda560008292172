#include "engine/isa.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace slipfork {
namespace {

Isa host_best() {
#ifdef SLIPFORK_X86_VARIANTS
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq"))
    return Isa::Avx512;
  if (__builtin_cpu_supports("avx2")) return Isa::Avx2;
#endif
  return Isa::Baseline;
}

Isa choose() {
  Isa isa = host_best();
  if (std::getenv("SLIPFORK_NO_AVX512") && isa == Isa::Avx512) isa = Isa::Avx2;
  if (const char* asked = std::getenv("SLIPFORK_ISA")) {
    Isa want = isa;
    if (std::strcmp(asked, "avx512") == 0) want = Isa::Avx512;
    else if (std::strcmp(asked, "avx2") == 0) want = Isa::Avx2;
    else if (std::strcmp(asked, "baseline") == 0) want = Isa::Baseline;
    else std::fprintf(stderr, "slipfork: SLIPFORK_ISA='%s' ignored (expected avx512, avx2 or baseline)\n", asked);
    if (want < isa) isa = want;  // never above what the host has
  }
  return isa;
}

}  // namespace

Isa kernel_isa() {
  static const Isa isa = choose();
  return isa;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::Avx512: return "avx512";
    case Isa::Avx2: return "avx2";
    default: return "baseline";
  }
}

}  // namespace slipfork
