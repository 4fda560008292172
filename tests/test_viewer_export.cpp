// Exports for viewers: extended XYZ and VTK PolyData (.vtp) of a snapshot,
// ranges of snapshots with a ParaView collection, a replica's frames, and
// their bad-input paths.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "engine/engine.hpp"
#include "storage/trajectory_file.hpp"
#include "storage/viewer_export.hpp"
#include "replica/fork.hpp"
#include "replica/replica.hpp"
#include "scenes.hpp"

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

const std::string kScene = "--set grains.n=200 --set box.lx=8 --set box.ly=5 ";

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A 200-grain trajectory to t = 2 with snapshots at t = 0, 1, 2.
std::string make_trajectory(const fs::path& dir) {
  const std::string traj = (dir / "t.h5").string();
  REQUIRE(run_slipfork("run " + kScene + "--until 2 --snapshot-every 1 --out " + traj) == 0);
  return traj;
}

Engine engine_at(const std::string& traj, double t) {
  TrajectoryFile file(traj);
  const Config& config = file.header().config;
  Engine engine(config, file.geometry());
  engine.restore(file.snapshot(std::llround(t / config.run.dt)));
  return engine;
}

double wrapped(double x, double l) {
  x -= l * std::floor(x / l);
  if (x >= l) x -= l;
  return x < 0 ? 0 : x;
}

// The values of the DataArray called `name`, as doubles.
std::vector<double> data_array(const std::string& xml, const std::string& name) {
  const auto at = xml.find("Name=\"" + name + "\"");
  REQUIRE(at != std::string::npos);
  const auto begin = xml.find('>', at) + 1, end = xml.find("</DataArray>", begin);
  std::istringstream in(xml.substr(begin, end - begin));
  std::vector<double> v;
  std::string token;
  while (in >> token) v.push_back(std::strtod(token.c_str(), nullptr));
  return v;
}

long attribute(const std::string& xml, const std::string& name) {
  const std::regex re(name + "=\"([0-9]+)\"");
  std::smatch m;
  REQUIRE(std::regex_search(xml, m, re));
  return std::stol(m[1]);
}

// (timestep, file) of every DataSet of a .pvd
std::vector<std::pair<double, std::string>> collection(const std::string& pvd) {
  const std::regex re("<DataSet timestep=\"([^\"]+)\"[^>]*file=\"([^\"]+)\"");
  std::vector<std::pair<double, std::string>> out;
  for (auto it = std::sregex_iterator(pvd.begin(), pvd.end(), re); it != std::sregex_iterator(); ++it)
    out.emplace_back(std::strtod((*it)[1].str().c_str(), nullptr), (*it)[2].str());
  return out;
}

std::size_t line_count(const std::string& s) { return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')); }

}  // namespace

TEST_CASE("export --format xyz writes extended XYZ whose numbers are the engine's doubles", "[viewer]") {
  const fs::path dir = scratch_dir("viewer_xyz");
  const std::string traj = make_trajectory(dir), xyz = (dir / "s.xyz").string();
  REQUIRE(run_slipfork("export " + traj + " --at 1 --format xyz -o " + xyz) == 0);
  CHECK_FALSE(fs::exists(xyz + ".tmp"));

  const Engine engine = engine_at(traj, 1);
  const Particles& p = engine.particles();
  const Config& c = engine.config();
  std::ifstream in(xyz);
  std::string line;
  REQUIRE(std::getline(in, line));
  CHECK(std::stol(line) == p.total());
  REQUIRE(std::getline(in, line));
  double d_max = 0;
  for (int k = 0; k < p.total(); ++k) d_max = std::max(d_max, 2 * p.radius[k]);
  const std::regex header(
      "Lattice=\"(\\S+) 0 0 0 (\\S+) 0 0 0 (\\S+)\" "
      "Properties=body:S:1:type:I:1:radius:R:1:mass:R:1:pos:R:3:velo:R:3:omega:R:3 pbc=\"T T F\" Time=(\\S+)");
  std::smatch m;
  REQUIRE(std::regex_match(line, m, header));
  CHECK(std::strtod(m[1].str().c_str(), nullptr) == c.box.lx);
  CHECK(std::strtod(m[2].str().c_str(), nullptr) == c.box.ly);
  CHECK(std::strtod(m[3].str().c_str(), nullptr) == engine.plate().Z + 2 * d_max);
  CHECK(std::strtod(m[4].str().c_str(), nullptr) == engine.time());

  const TopPlate& plate = engine.plate();
  for (int k = 0; k < p.total(); ++k) {
    REQUIRE(std::getline(in, line));
    std::istringstream fields(line);
    std::string body;
    int type;
    fields >> body >> type;
    std::vector<double> v;
    std::string token;
    while (fields >> token) v.push_back(std::strtod(token.c_str(), nullptr));
    REQUIRE(v.size() == 11);  // radius mass x y z vx vy vz wx wy wz
    const bool grain = k < p.n_grains, bottom = !grain && k < p.first_top();
    CHECK(body == (grain ? "G" : bottom ? "B" : "T"));
    CHECK(type == (grain ? 2 : bottom ? 1 : 3));
    CHECK(v[0] == p.radius[k]);
    CHECK(v[1] == (grain ? engine.geometry().grain_mass[k] : c.plates.sphere_mass));
    const double x = grain || bottom ? p.x[k] : plate.offset_x[k - p.first_top()] + plate.X;
    CHECK(v[2] == wrapped(x, c.box.lx));
    CHECK(v[3] == wrapped(p.y[k], c.box.ly));
    CHECK(v[2] >= 0.0);
    CHECK(v[2] < c.box.lx);
    CHECK(v[4] == p.z[k]);
    if (grain) {
      CHECK(v[5] == p.vx[k]);
      CHECK(v[6] == p.vy[k]);
      CHECK(v[7] == p.vz[k]);
      CHECK(v[8] == p.wx[k]);
      CHECK(v[9] == p.wy[k]);
      CHECK(v[10] == p.wz[k]);
    } else {
      CHECK(v[5] == (bottom ? 0.0 : plate.VX));
      CHECK(v[6] == 0.0);
      CHECK(v[7] == (bottom ? 0.0 : plate.VZ));
      CHECK(v[8] == 0.0);
      CHECK(v[9] == 0.0);
      CHECK(v[10] == 0.0);
    }
  }
  CHECK_FALSE(std::getline(in, line));
  fs::remove_all(dir);
}

namespace {

// Checks the .vtp export of the snapshot at t = 2 against the engine; returns
// the number of sliding contacts.
int check_vtp(const std::string& traj, const std::string& vtp) {
  REQUIRE(run_slipfork("export " + traj + " --at 2 --format vtk -o " + vtp) == 0);
  const std::string xml = read_all(vtp);
  const Engine engine = engine_at(traj, 2);
  const Particles& p = engine.particles();
  const double lx = engine.config().box.lx, ly = engine.config().box.ly, mu = engine.config().contact.mu;
  const int n = p.total();

  CHECK(attribute(xml, "NumberOfPoints") == n);
  const auto points = data_array(xml, "Points");
  REQUIRE(points.size() == 3u * n);
  CHECK(data_array(xml, "type").size() == static_cast<std::size_t>(n));
  CHECK(data_array(xml, "radius").size() == static_cast<std::size_t>(n));
  CHECK(data_array(xml, "mass").size() == static_cast<std::size_t>(n));
  CHECK(data_array(xml, "velocity").size() == 3u * n);
  CHECK(data_array(xml, "omega").size() == 3u * n);
  for (int k = 0; k < n; ++k) CHECK(points[3 * k + 2] == p.z[k]);
  CHECK(data_array(xml, "TimeValue").at(0) == engine.time());

  // Touching pairs counted here from positions and radii alone: every grain
  // against every later sphere, at the minimum image.
  std::set<std::pair<int, int>> touching, crossing;
  for (int i = 0; i < p.n_grains; ++i)
    for (int j = i + 1; j < n; ++j) {
      double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j];
      const double dz = p.z[i] - p.z[j];
      dx -= lx * std::round(dx / lx);
      dy -= ly * std::round(dy / ly);
      const double radsum = p.radius[i] + p.radius[j];
      if (dx * dx + dy * dy + dz * dz >= radsum * radsum) continue;
      touching.insert({i, j});
      // the wrapped points of the file on opposite sides of a boundary
      if (std::fabs(points[3 * i] - points[3 * j]) > 0.5 * lx || std::fabs(points[3 * i + 1] - points[3 * j + 1]) > 0.5 * ly)
        crossing.insert({i, j});
    }
  REQUIRE(touching.size() > 100);
  const long lines = attribute(xml, "NumberOfLines");
  const long skipped = std::lround(data_array(xml, "periodic_contacts_skipped").at(0));
  CHECK(std::lround(data_array(xml, "contacts").at(0)) == static_cast<long>(touching.size()));
  CHECK(skipped == static_cast<long>(crossing.size()));
  CHECK(lines + skipped == static_cast<long>(touching.size()));

  const auto connectivity = data_array(xml, "connectivity"), offsets = data_array(xml, "offsets");
  REQUIRE(connectivity.size() == 2u * static_cast<std::size_t>(lines));
  REQUIRE(offsets.size() == static_cast<std::size_t>(lines));
  std::set<std::pair<int, int>> drawn;
  for (long l = 0; l < lines; ++l) {
    CHECK(offsets[l] == 2.0 * (l + 1));
    drawn.insert({static_cast<int>(connectivity[2 * l]), static_cast<int>(connectivity[2 * l + 1])});
  }
  std::set<std::pair<int, int>> expected;
  for (const auto& pair : touching)
    if (!crossing.count(pair)) expected.insert(pair);
  CHECK(drawn == expected);

  const auto fn = data_array(xml, "normal_force"), ft = data_array(xml, "tangential_force");
  const auto overlap = data_array(xml, "overlap"), sliding = data_array(xml, "sliding");
  REQUIRE(fn.size() == static_cast<std::size_t>(lines));
  REQUIRE(ft.size() == fn.size());
  REQUIRE(overlap.size() == fn.size());
  REQUIRE(sliding.size() == fn.size());
  int slides = 0, with_spring = 0;
  for (long l = 0; l < lines; ++l) {
    CHECK(std::isfinite(fn[l]));
    CHECK(fn[l] >= 0.0);
    CHECK(ft[l] >= 0.0);
    CHECK(overlap[l] > 0.0);
    CHECK((sliding[l] == 0.0 || sliding[l] == 1.0));
    if (sliding[l] == 1.0) {
      ++slides;
      CHECK(ft[l] == Approx(mu * fn[l]).epsilon(1e-9));
    } else {
      CHECK(ft[l] < mu * fn[l]);
    }
    with_spring += ft[l] > 0;
    const int i = static_cast<int>(connectivity[2 * l]), j = static_cast<int>(connectivity[2 * l + 1]);
    double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j];
    dx -= lx * std::round(dx / lx);
    dy -= ly * std::round(dy / ly);
    const double dz = p.z[i] - p.z[j];
    CHECK(overlap[l] == Approx(p.radius[i] + p.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz)).margin(1e-14));
  }
  CHECK(with_spring > 0);  // the stored history springs are used
  // The same records as the library's contact network (evaluate_contact on the state).
  std::size_t l = 0;
  for (const ContactRecord& c : contact_network(engine)) {
    if (c.crosses_boundary) continue;
    REQUIRE(l < fn.size());
    CHECK(fn[l] == c.normal_force);
    CHECK(ft[l] == c.tangential_force);
    CHECK(sliding[l] == (c.sliding ? 1.0 : 0.0));
    ++l;
  }
  CHECK(l == fn.size());
  // The force scale: the top plate's contacts carry the load P0 Lx Ly (at
  // rest, |F_n| summed is at least its vertical part).
  double top_load = 0;
  for (const ContactRecord& c : contact_network(engine))
    if (c.j >= p.first_top()) top_load += c.normal_force;
  const double load = engine.config().load.p0 * lx * ly;
  CHECK(top_load > 0.9 * load);
  CHECK(top_load < 1.5 * load);
  return slides;
}

}  // namespace

TEST_CASE("export --format vtk writes the spheres and the contact network with the contact law's forces", "[viewer]") {
  const fs::path dir = scratch_dir("viewer_vtp");
  const std::string traj = make_trajectory(dir);
  check_vtp(traj, (dir / "s.vtp").string());
  // low friction: contacts at the Coulomb cap, flagged sliding (the fixed
  // bottom: its shear starts at once, while a loaded one's layer sticks at t = 2)
  const std::string slippery = (dir / "mu.h5").string();
  REQUIRE(run_slipfork("run " + kScene + "--set contact.mu=0.1 --set plates.bottom=fixed --until 2 --snapshot-every 1 --out " +
                       slippery) == 0);
  CHECK(check_vtp(slippery, (dir / "mu.vtp").string()) > 10);
  fs::remove_all(dir);
}

TEST_CASE("export --from --to writes one file per snapshot in the range and a ParaView collection", "[viewer]") {
  const fs::path dir = scratch_dir("viewer_range");
  const std::string traj = make_trajectory(dir);
  const std::string prefix = (dir / "slip").string();
  std::string err;
  REQUIRE(run_slipfork("export " + traj + " --from 0.5 --to 2 --format vtk -o " + prefix, &err) == 0);
  CHECK(fs::exists(prefix + "_000000.vtp"));
  CHECK(fs::exists(prefix + "_000001.vtp"));
  CHECK_FALSE(fs::exists(prefix + "_000002.vtp"));
  const auto frames = collection(read_all(prefix + ".pvd"));
  REQUIRE(frames.size() == 2);
  CHECK(frames[0] == std::make_pair(1.0, std::string("slip_000000.vtp")));
  CHECK(frames[1] == std::make_pair(2.0, std::string("slip_000001.vtp")));
  // each frame is that snapshot's single export
  REQUIRE(run_slipfork("export " + traj + " --at 1 --format vtk -o " + (dir / "one.vtp").string()) == 0);
  CHECK(read_all(prefix + "_000000.vtp") == read_all(dir / "one.vtp"));

  // the whole trajectory as xyz: three frames, no collection
  const std::string xyz = (dir / "all").string();
  REQUIRE(run_slipfork("export " + traj + " --from 0 --to 2 --format xyz -o " + xyz) == 0);
  for (int k = 0; k < 3; ++k) {
    const std::string f = xyz + "_00000" + std::to_string(k) + ".xyz";
    REQUIRE(fs::exists(f));
    std::ifstream in(f);
    std::string first, second;
    std::getline(in, first);
    std::getline(in, second);
    CHECK(second.find("Time=" + std::to_string(k)) != std::string::npos);
  }
  CHECK_FALSE(fs::exists(xyz + ".pvd"));

  // a range holding no snapshot: exit 2 naming the range and the snapshot times
  REQUIRE(run_slipfork("export " + traj + " --from 0.2 --to 0.7 --format vtk -o " + (dir / "none").string(), &err) == 2);
  CHECK(err.find("[0.2, 0.7]") != std::string::npos);
  CHECK(err.find("snapshot times: 0 1 2") != std::string::npos);
  CHECK(line_count(err) == 1);
  CHECK_FALSE(fs::exists(dir / "none_000000.vtp"));
  CHECK_FALSE(fs::exists(dir / "none.pvd"));
  fs::remove_all(dir);
}

TEST_CASE("fork --frames writes the perturbed replica's frames and leaves its CSV unchanged", "[viewer]") {
  const fs::path dir = scratch_dir("viewer_frames");
  const std::string traj = make_trajectory(dir);
  const std::string fork = "fork " + traj + " --at 1 --kind P+ --omega 3 --alpha 0.02 --tau 1";
  std::string plain, framed, xyz_out;
  REQUIRE(run_slipfork(fork, nullptr, &plain) == 0);
  const std::string prefix = (dir / "replica").string();
  REQUIRE(run_slipfork(fork + " --frames-every 50 --frames " + prefix, nullptr, &framed) == 0);
  CHECK(framed == plain);  // byte for byte
  CHECK(plain.rfind("z,dx,response\n", 0) == 0);

  // omega = 3 needs no step division (k = 1): tau = 1 is 200 steps, frames at 0, 50, ..., 200
  const auto frames = collection(read_all(prefix + ".pvd"));
  REQUIRE(frames.size() == 5);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    CHECK(frames[k].first == Approx(1.0 + 0.25 * static_cast<double>(k)).margin(1e-12));
    CHECK(fs::exists(dir / frames[k].second));
  }
  CHECK_FALSE(fs::exists(prefix + "_000005.vtp"));

  // the last frame is the perturbed replica at t + tau: its top plate height
  // is run_replica's, bit for bit, and not the reference's
  const TrajectoryFile file(traj);
  const ForkPoint point = fork_at(file, 1.0);
  Perturbation p;
  p.kind = PulseKind::PressurePlus;
  p.omega = 3;
  p.alpha = 0.02;
  p.tau = 1;
  const ReplicaEnd perturbed = run_replica(point, 1, 1.0, &p);
  const ReplicaEnd reference = run_replica(point, 1, 1.0, nullptr);
  const std::string last = read_all(dir / frames.back().second);
  const auto pts = data_array(last, "Points");
  const int first_top = static_cast<int>(point.state.x.size() + file.geometry().bottom_x.size());
  CHECK(pts.at(3 * first_top + 2) == perturbed.plate_Z);
  CHECK(pts.at(3 * first_top + 2) != reference.plate_Z);

  // xyz frames: the same count, no collection
  const std::string xprefix = (dir / "rx").string();
  REQUIRE(run_slipfork(fork + " --frames-every 60 --frames " + xprefix + " --frames-format xyz", nullptr, &xyz_out) == 0);
  CHECK(xyz_out == plain);
  for (int k = 0; k < 4; ++k) CHECK(fs::exists(xprefix + "_00000" + std::to_string(k) + ".xyz"));  // 0, 60, 120, 180
  CHECK_FALSE(fs::exists(xprefix + "_000004.xyz"));
  CHECK_FALSE(fs::exists(xprefix + ".pvd"));
  fs::remove_all(dir);
}

TEST_CASE("bad input to the viewer exports exits 2 with one line and writes nothing", "[viewer][cli]") {
  const fs::path dir = scratch_dir("viewer_errors");
  const std::string traj = make_trajectory(dir);
  const std::string out = (dir / "out").string();
  const std::string fork = "fork " + traj + " --at 1 --kind P+ --omega 3 --alpha 0.02 --tau 1 ";
  struct Case {
    std::string what, args, expected;
  };
  const std::vector<Case> cases = {
      {"unknown format", "export " + traj + " --at 1 --format pdb -o " + out, "--format"},
      {"unknown format in a range", "export " + traj + " --from 0 --to 2 --format vtu -o " + out, "--format"},
      {"--at with a range", "export " + traj + " --at 1 --from 0 --to 2 --format xyz -o " + out, "--at"},
      {"neither --at nor a range", "export " + traj + " --format xyz -o " + out, "--at"},
      {"--from without --to", "export " + traj + " --from 0 --format xyz -o " + out, "--to"},
      {"--from after --to", "export " + traj + " --from 2 --to 1 --format xyz -o " + out, "--from"},
      {"no snapshot at --at", "export " + traj + " --at 0.5 --format vtk -o " + out, "no snapshot at t = 0.5"},
      {"unwritable file", "export " + traj + " --at 1 --format xyz -o " + (dir / "no/such/dir/f.xyz").string(), "f.xyz"},
      {"unwritable prefix", "export " + traj + " --from 0 --to 2 --format vtk -o " + (dir / "no/such/p").string(), "p_000000.vtp"},
      {"--frames-every 0", fork + "--frames-every 0 --frames " + out, "--frames-every"},
      {"--frames-every negative", fork + "--frames-every -3 --frames " + out, "--frames-every"},
      {"--frames without --frames-every", fork + "--frames " + out, "--frames-every"},
      {"--frames-every without --frames", fork + "--frames-every 10", "--frames"},
      {"unknown frame format", fork + "--frames-every 10 --frames " + out + " --frames-format pdb", "--frames-format"},
      {"unwritable frames", fork + "--frames-every 10 --frames " + (dir / "no/such/f").string(), "f_000000.vtp"},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    std::string err, stdout_text;
    CHECK(run_slipfork(c.args, &err, &stdout_text) == 2);
    CHECK(err.find(c.expected) != std::string::npos);
    CHECK(line_count(err) == 1);
    CHECK(stdout_text.empty());
  }
  // nothing was written: only the trajectory (t.h5, one file once its run finished) is in the directory
  std::vector<std::string> left;
  for (const auto& entry : fs::directory_iterator(dir)) left.push_back(entry.path().filename().string());
  std::sort(left.begin(), left.end());
  CHECK(left == std::vector<std::string>{"t.h5"});
  fs::remove_all(dir);
}
