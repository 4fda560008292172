// Every host computes the same bits: the kernels compiled for AVX-512, AVX2
// and baseline x86-64 (engine/isa.hpp, forced with SLIPFORK_ISA) give the
// same driven trajectory and the same batched sweep, bit for bit, and the
// batched sweep equals the solo one. On a host without AVX-512 (or AVX2) the
// higher variants fall back to what it has, so the comparison is weaker there
// but still holds. Both bottom plates, fixed and loaded.
#include <catch2/catch.hpp>

#include <string>

#include "engine/isa.hpp"
#include "sweep_helpers.hpp"
#include "trajectory_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;

TEST_CASE("the AVX-512, AVX2 and baseline kernels give the same driven trajectory and batched sweep", "[isa]") {
  const fs::path root = fs::temp_directory_path() / ("slipfork_isa_" + std::to_string(::getpid()));
  fs::remove_all(root);
  // The sweep drives the small scene to t = 60 (the driven step under each
  // variant), then forks 15 lanes at k = 1 (7 frequencies x 2 kinds + the
  // reference: one batch of 16) and 2 + the reference at k = 5 (alone) before
  // each of 2 slips.
  const std::string bottom = GENERATE(as<std::string>{}, "fixed", "loaded");
  INFO("plates.bottom = " << bottom);
  JobSpec job;
  job.scene->replace(job.scene->find("plates.bottom = \"fixed\""), std::string("plates.bottom = \"fixed\"").size(),
                     "plates.bottom = \"" + bottom + "\"");
  job.pulses = "omega = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 300.0]\nkinds = [\"P+\", \"P-\"]\nalpha = [0.02]\ntau = 2.0\n";
  std::map<std::string, std::string> curves, tables;
  for (const std::string isa : {"avx512", "avx2", "baseline", "solo"}) {
    const fs::path dir = root / isa;
    fs::create_directories(dir);
    const std::string env = "SLIPFORK_ISA=" + std::string(isa == "solo" ? "avx512" : isa) + " ";
    INFO("variant " << isa << " (this host's best: " << isa_name(kernel_isa()) << ")");
    write_text(dir / "job.toml", job.text());
    const Outcome sweep = run_in(dir, env + binary() + " sweep job.toml" + (isa == "solo" ? " --replicas solo" : ""));
    INFO(sweep.err);
    REQUIRE(sweep.code == 0);
    const Outcome c = slipfork_in(dir, "table results.h5 --curves");
    const Outcome t = slipfork_in(dir, "table results.h5");
    REQUIRE(c.code == 0);
    REQUIRE(t.code == 0);
    curves[isa] = c.out;
    tables[isa] = t.out;
    if (isa != "avx512") {
      check_same_trajectory((root / "avx512" / "traj.h5").string(), (dir / "traj.h5").string());
      CHECK(curves[isa] == curves["avx512"]);
      CHECK(tables[isa] == tables["avx512"]);
    }
  }
  // the comparison compared something: the 16 replicas of at least 2 forks each slip
  CHECK(lines_of(curves["avx512"]).size() >= 1 + 2 * 2 * 16);
  fs::remove_all(root);
}
