// Bad input: one clear line naming the key or file, exit code 2, and no
// output file created or touched. A run that turns unphysical stops with
// exit 3 and keeps its last good snapshot.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <signal.h>
#include <unistd.h>

#include "engine/prepare.hpp"
#include "storage/trajectory_file.hpp"
#include "scenes.hpp"
#include "sweep_helpers.hpp"  // read_text

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

const std::string kScene = "--set grains.n=200 --set box.lx=8 --set box.ly=5 ";

struct Case {
  std::string what, args, expected;
};

}  // namespace

TEST_CASE("bad input to slipfork run exits 2 with a message and creates nothing", "[cli]") {
  const fs::path dir = scratch_dir("cli_run");
  const std::string out = (dir / "t.h5").string();
  {
    std::ofstream(dir / "unknown.toml") << "[grains]\nn = 100\ncolour = 3\n";
    std::ofstream(dir / "wrongtype.toml") << "[grains]\nn = \"many\"\n";
    std::ofstream(dir / "broken.toml") << "[grains\nn = 100\n";
  }
  const std::vector<Case> cases = {
      {"unknown key by --set", "--set grains.colour=3", "grains.colour"},
      {"unknown key in a file", "--config " + (dir / "unknown.toml").string(), "grains.colour"},
      {"wrong type by --set", "--set grains.n=1.5", "grains.n"},
      {"wrong type in a file", "--config " + (dir / "wrongtype.toml").string(), "grains.n"},
      {"invalid TOML", "--config " + (dir / "broken.toml").string(), "broken.toml"},
      {"unreadable configuration file", "--config " + (dir / "missing.toml").string(), "missing.toml"},
      {"dt <= 0", "--set run.dt=0", "run.dt"},
      {"negative dt", "--set run.dt=-0.001", "run.dt"},
      {"dt above the stability limit", "--set run.dt=0.05", "run.dt"},
      {"negative friction", "--set contact.mu=-1", "contact.mu"},
      {"no grains", "--set grains.n=0", "grains.n"},
      {"more grains than fit the box", "--set box.lz=4 --set grains.n=5000", "grains.n"},
      {"box too small for the neighbour cells", "--set box.ly=2", "box.ly"},
      {"--set without a value", "--set grains.n", "KEY=VALUE"},
      {"until <= 0", "--until 0", "--until"},
      {"until off the step grid", "--until 1.0001", "--until"},
  };
  for (const Case& c : cases) {
    SECTION(c.what) {
      std::string err;
      const std::string until = c.args.find("--until") == std::string::npos ? " --until 1" : "";
      const int code = run_slipfork("run " + kScene + c.args + until + " --out " + out, &err);
      INFO(c.what << ": " << err);
      CHECK(code == 2);
      CHECK(err.find(c.expected) != std::string::npos);
      CHECK(std::count(err.begin(), err.end(), '\n') <= 2);  // one clear line (CLI11 may add a hint line)
      CHECK_FALSE(fs::exists(out));
      CHECK_FALSE(fs::exists(out + ".tmp"));
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("bad input against an existing file exits 2 and leaves the file untouched", "[cli]") {
  const fs::path dir = scratch_dir("cli_file");
  const std::string traj = (dir / "t.h5").string();
  REQUIRE(run_slipfork("run " + kScene + "--until 1 --snapshot-every 0.5 --out " + traj) == 0);
  const std::string before = read_text(traj);
  const auto mtime = fs::last_write_time(traj);
  const std::string foreign = (dir / "notes.txt").string();
  std::ofstream(foreign) << "not a trajectory\n";
  const std::string foreign_before = read_text(foreign);

  const std::vector<Case> cases = {
      {"resume with a conflicting configuration", "run --set contact.mu=0.3 --until 2 --out " + traj, "contact.mu"},
      {"resume with a configuration file that conflicts", "run " + kScene + "--set seed=7 --until 2 --out " + traj, "seed"},
      {"a foreign file as the output", "run " + kScene + "--until 1 --out " + foreign, "notes.txt"},
      {"info of a foreign file", "info " + foreign, "not an HDF5 file"},
      {"info of a missing file", "info " + (dir / "nothing.h5").string(), "nothing.h5"},
      {"slips with a negative threshold", "slips " + traj + " --threshold -1", "--threshold"},
      {"export at a time with no snapshot", "export " + traj + " --at 0.25 --format lammps-data -o " + (dir / "x.data").string(), "no snapshot at t = 0.25"},
      {"export in an unknown format", "export " + traj + " --at 0.5 --format pdb -o " + (dir / "x.data").string(), "--format"},
      {"an unknown subcommand", "frobnicate", "frobnicate"},
  };
  for (const Case& c : cases) {
    SECTION(c.what) {
      std::string err;
      const int code = run_slipfork(c.args, &err);
      INFO(c.what << ": " << err);
      CHECK(code == 2);
      CHECK(err.find(c.expected) != std::string::npos);
      CHECK(read_text(traj) == before);
      CHECK(fs::last_write_time(traj) == mtime);
      CHECK(read_text(foreign) == foreign_before);
      CHECK_FALSE(fs::exists(dir / "x.data"));
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("a non-finite value stops the engine naming the step, grain and quantity", "[cli]") {
  Engine engine = prepare(small_scene());
  engine.run_steps(5);
  engine.mutable_particles().vy[17] = std::numeric_limits<double>::quiet_NaN();
  try {
    engine.step();
    FAIL("no error");
  } catch (const SimulationError& e) {
    const std::string msg = e.what();
    INFO(msg);
    CHECK(msg.find("step 6") != std::string::npos);
    CHECK(msg.find("grain 17") != std::string::npos);
    // the NaN velocity moved the position in the drift first
    CHECK(msg.find("non-finite y") != std::string::npos);
  }
}

TEST_CASE("a non-finite spin alone stops the engine in the step it appears", "[cli]") {
  // Grain 17 far above the top plate, touching nothing: its NaN spin reaches
  // no other value, so only the test of the spins can see it.
  Engine engine = prepare(small_scene());
  engine.run_steps(5);
  Particles& p = engine.mutable_particles();
  p.z[17] = engine.plate().Z + 100 * p.radius[17];
  p.wz[17] = std::numeric_limits<double>::quiet_NaN();
  try {
    engine.step();
    FAIL("no error");
  } catch (const SimulationError& e) {
    const std::string msg = e.what();
    INFO(msg);
    CHECK(msg.find("step 6: grain 17 has non-finite wz") != std::string::npos);
  }
}

TEST_CASE("an overlap above the guard stops the run with exit 3, the last snapshot intact", "[cli]") {
  const fs::path dir = scratch_dir("cli_guard");
  const std::string traj = (dir / "t.h5").string();
  // A trajectory whose latest snapshot sends grain 0 at grain 1 at high
  // speed: its overlap exceeds guard.max_overlap within a few steps.
  const Config config = small_scene();
  Engine engine = prepare(config);
  DynamicState state = engine.capture();
  double dx = state.x[1] - state.x[0], dy = state.y[1] - state.y[0], dz = state.z[1] - state.z[0];
  const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
  state.vx[0] = 200 * dx / r;
  state.vy[0] = 200 * dy / r;
  state.vz[0] = 200 * dz / r;
  TrajectoryHeader header{config, to_toml(config), kTrajectoryFormatVersion, code_version(), 100, 10};
  Series rows;
  rows.record(engine);
  TrajectoryFile::create(traj, header, engine.geometry(), rows, state);
  const std::string before = read_text(traj);

  std::string err;
  const int code = run_slipfork("run --until 1 --out " + traj, &err);
  INFO(err);
  CHECK(code == 3);
  CHECK(err.find("step ") != std::string::npos);
  CHECK(err.find("grain 0") != std::string::npos);
  CHECK(err.find("overlap") != std::string::npos);
  CHECK(err.find("last good snapshot, step 0") != std::string::npos);
  CHECK(read_text(traj) == before);
  fs::remove_all(dir);
}

TEST_CASE("a second writer of the same trajectory is refused while the first runs", "[cli]") {
  const fs::path dir = scratch_dir("cli_lock");
  const std::string traj = (dir / "t.h5").string();
  // The first run holds traj.h5.lock for its whole life (a few seconds).
  const std::string first = std::string(SLIPFORK_BINARY) + " run " + kScene + "--until 400 --out " + traj +
                            " >/dev/null 2>&1 & echo $! > " + (dir / "pid").string();
  REQUIRE(std::system(first.c_str()) == 0);
  // wait until the first run has made its file, then try a second writer
  for (int k = 0; k < 200 && !fs::exists(traj); ++k) ::usleep(20000);
  REQUIRE(fs::exists(traj));
  std::string err;
  const int code = run_slipfork("run --until 400 --out " + traj, &err);
  std::ifstream pid_file(dir / "pid");
  long pid = 0;
  pid_file >> pid;
  ::kill(static_cast<pid_t>(pid), SIGKILL);
  INFO(err);
  CHECK(code == 2);
  CHECK(err.find("being written by another slipfork process") != std::string::npos);
  fs::remove_all(dir);
}
