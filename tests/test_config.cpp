// Configuration: every key documented, stored text round-trips exactly,
// overrides apply after the file.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/config.hpp"
#include "scenes.hpp"

using namespace slipfork;

TEST_CASE("every configuration key is documented in docs/configuration.md", "[config]") {
  std::ifstream in(std::string(SLIPFORK_SOURCE_DIR) + "/docs/configuration.md");
  REQUIRE(in);
  std::stringstream text;
  text << in.rdbuf();
  for (const auto& key : config_keys()) {
    INFO(key.name);
    CHECK(text.str().find("`" + key.name + "`") != std::string::npos);
  }
}

TEST_CASE("the stored configuration text parses back to the same values, bit for bit", "[config]") {
  const Config original = load_config("", {"contact.kn=1234.5678901234567", "run.dt=0.0031", "seed=99",
                                            "grains.polydispersity=0.1", "drive.vd=0.0123456789"});
  const Config back = parse_config_text(to_toml(original), "stored");
  CHECK(differing_keys(original, back).empty());
  CHECK(back.contact.kn == original.contact.kn);
  CHECK(back.run.dt == original.run.dt);
}

TEST_CASE("k_t defaults to 2/7 k_n unless set, and overrides apply after the file", "[config]") {
  const auto dir = testing::scratch_dir("config");
  const auto path = (dir / "c.toml").string();
  std::ofstream(path) << "[contact]\nkn = 700\n[grains]\nn = 300\n";
  const Config from_file = load_config(path, {});
  CHECK(from_file.kt_resolved() == 700.0 * 2.0 / 7.0);
  CHECK(from_file.grains.n == 300);
  const Config overridden = load_config(path, {"grains.n=250", "contact.kt=100"});
  CHECK(overridden.grains.n == 250);
  CHECK(overridden.kt_resolved() == 100.0);
  CHECK(overridden.contact.kn == 700.0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("test names are safe for ctest's list handling", "[config]") {
  // A ';' or a bracket in a test name merges ctest's entries silently, so
  // later tests would never run under ctest. Scan the test sources.
  for (const auto& entry : std::filesystem::directory_iterator(std::string(SLIPFORK_SOURCE_DIR) + "/tests")) {
    if (entry.path().extension() != ".cpp") continue;
    std::ifstream in(entry.path());
    std::string line;
    while (std::getline(in, line)) {
      const auto at = line.find("TEST_CASE(\"");
      if (at == std::string::npos) continue;
      const auto start = at + 11, end = line.find('"', start);
      const std::string name = line.substr(start, end - start);
      INFO(entry.path().filename().string() << ": " << name);
      CHECK(name.find_first_of(";[]") == std::string::npos);
    }
  }
}
