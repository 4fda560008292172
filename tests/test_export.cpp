// The LAMMPS data export: every number reads back to the engine's double.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "engine/engine.hpp"
#include "engine/trajectory_file.hpp"
#include "scenes.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

TEST_CASE("export writes a LAMMPS data file whose numbers round-trip the snapshot exactly", "[export]") {
  const fs::path dir = scratch_dir("export");
  const std::string traj = (dir / "t.h5").string(), data = (dir / "t.data").string();
  REQUIRE(run_slipfork("run --set grains.n=200 --set box.lx=8 --set box.ly=5 --until 2 --snapshot-every 1 --out " + traj) == 0);
  std::string err;
  REQUIRE(run_slipfork("export " + traj + " --at 1 --format lammps-data -o " + data, &err) == 0);

  TrajectoryFile file(traj);
  const Config& config = file.header().config;
  Engine engine(config, file.geometry());
  engine.restore(file.snapshot(std::llround(1.0 / config.run.dt)));
  const Particles& p = engine.particles();

  std::ifstream in(data);
  std::string line;
  std::map<std::string, long> counts;
  std::vector<std::vector<double>> atoms(p.total()), velocities(p.total());
  std::string section;
  while (std::getline(in, line)) {
    if (line.find(" atoms") != std::string::npos && std::isdigit(static_cast<unsigned char>(line[0])))
      counts["atoms"] = std::stol(line);
    if (line.rfind("Atoms", 0) == 0 || line.rfind("Velocities", 0) == 0) {
      section = line.substr(0, line.find(' ') == std::string::npos ? line.size() : line.find(' '));
      continue;
    }
    std::istringstream fields(line);
    long id;
    if (section.empty() || !(fields >> id)) continue;
    std::vector<double> values;
    std::string token;
    while (fields >> token) values.push_back(std::strtod(token.c_str(), nullptr));
    REQUIRE(id >= 1);
    REQUIRE(id <= p.total());
    (section == "Atoms" ? atoms : velocities)[id - 1] = values;
  }
  CHECK(counts["atoms"] == p.total());
  const double lx = config.box.lx, ly = config.box.ly;
  int grains = 0, bottom = 0, top = 0;
  for (int k = 0; k < p.total(); ++k) {
    const auto& a = atoms[k];  // type diameter density x y z ix iy iz
    REQUIRE(a.size() == 9);
    const int type = static_cast<int>(a[0]);
    const bool is_grain = k < p.n_grains, is_bottom = !is_grain && k < p.first_top();
    CHECK(type == (is_grain ? 2 : is_bottom ? 1 : 3));
    grains += type == 2;
    bottom += type == 1;
    top += type == 3;
    CHECK(a[1] == 2 * p.radius[k]);  // 17 digits: the same double
    CHECK(a[3] >= 0.0);
    CHECK(a[3] < lx);
    CHECK(a[4] >= 0.0);
    CHECK(a[4] < ly);
    if (is_grain) {
      // mass = density * pi/6 d^3, to the rounding of one product and quotient
      CHECK(a[2] * std::numbers::pi / 6 * a[1] * a[1] * a[1] == Approx(1.0 / p.inv_mass[k]).epsilon(1e-14));
      // the unwrapped position is the engine's, to the rounding of one wrap
      CHECK(a[3] + lx * a[6] == Approx(p.x[k] + lx * p.image_x[k]).margin(1e-12));
      CHECK(a[4] + ly * a[7] == Approx(p.y[k] + ly * p.image_y[k]).margin(1e-12));
      CHECK(a[5] == p.z[k]);
      const auto& v = velocities[k];
      REQUIRE(v.size() == 6);
      CHECK(v[0] == p.vx[k]);
      CHECK(v[1] == p.vy[k]);
      CHECK(v[2] == p.vz[k]);
      CHECK(v[3] == p.wx[k]);
      CHECK(v[4] == p.wy[k]);
      CHECK(v[5] == p.wz[k]);
    } else if (!is_bottom) {
      CHECK(a[5] == engine.plate().Z);
      CHECK(velocities[k][0] == engine.plate().VX);
    }
  }
  CHECK(grains == p.n_grains);
  CHECK(bottom == p.n_bottom);
  CHECK(top == p.n_top);
  fs::remove_all(dir);
}

TEST_CASE("series prints the stored time series as CSV with exact numbers", "[export]") {
  const fs::path dir = scratch_dir("series");
  const std::string traj = (dir / "t.h5").string();
  REQUIRE(run_slipfork("run --set grains.n=200 --set box.lx=8 --set box.ly=5 --until 1 --series-every 10 --out " + traj) == 0);
  std::string out;
  REQUIRE(run_slipfork("series " + traj, nullptr, &out) == 0);
  std::istringstream lines(out);
  std::string line;
  std::getline(lines, line);
  // the columns users' scripts read, then Z_bottom last
  CHECK(line == "step,t,X,Z,V_x,X_a,sigma,W,kinetic_energy,Z_bottom");
  const Series s = TrajectoryFile(traj).series();
  REQUIRE(s.size() == 21);  // steps 0, 10, ..., 200
  for (std::size_t k = 0; k < s.size(); ++k) {
    REQUIRE(std::getline(lines, line));
    std::vector<double> v;
    std::istringstream fields(line);
    std::string token;
    while (std::getline(fields, token, ',')) v.push_back(std::strtod(token.c_str(), nullptr));
    REQUIRE(v.size() == 10);
    CHECK(v[0] == static_cast<double>(s.step[k]));
    CHECK(v[1] == s.t[k]);
    CHECK(v[2] == s.X[k]);
    CHECK(v[4] == s.V_x[k]);
    CHECK(v[6] == s.sigma[k]);
    CHECK(v[7] == s.W[k]);
    CHECK(v[9] == s.Z_bottom[k]);
    CHECK(v[9] == 0.0);  // a fixed bottom plate, its spheres' centres at z = 0
  }
  fs::remove_all(dir);
}
