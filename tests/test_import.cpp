// `slipfork run --from-data`: a LAMMPS data file in slipfork's export
// convention as the t = 0 state of a new trajectory.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "analysis/slips.hpp"
#include "engine/hdf5_util.hpp"
#include "engine/lammps_export.hpp"
#include "engine/lammps_import.hpp"
#include "engine/trajectory_file.hpp"
#include "scenes.hpp"
#include "sweep_helpers.hpp"  // read_text

using namespace slipfork;
using namespace slipfork::testing;
namespace fs = std::filesystem;

namespace {

std::vector<std::string> split_lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out.push_back(line);
  return out;
}

void write_lines(const fs::path& p, const std::vector<std::string>& lines) {
  std::ofstream out(p, std::ios::binary);
  for (const auto& l : lines) out << l << "\n";
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  std::string t;
  while (in >> t) out.push_back(t);
  return out;
}

std::vector<std::string> fields_csv(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  std::string t;
  while (std::getline(in, t, ',')) out.push_back(t);
  return out;
}

std::string join(const std::vector<std::string>& f) {
  std::string s;
  for (const auto& t : f) s += (s.empty() ? "" : " ") + t;
  return s;
}

// The small scene of the other tests: 200 grains, box 8 x 5.
const std::string kScene = "--set grains.n=200 --set box.lx=8 --set box.ly=5 --set drive.vd=0.1";
const std::string kBox = "--set box.lx=8 --set box.ly=5 --set drive.vd=0.1";

// A small trajectory and its export at t = 2 (moving grains: velocities
// and spins are non-zero), made once for every test of this file.
struct Exported {
  fs::path dir, traj, data;
  ~Exported() {
    std::error_code ignored;
    if (!dir.empty()) fs::remove_all(dir, ignored);
  }
};
const Exported& exported() {
  static Exported x;
  if (x.dir.empty()) {
    x.dir = scratch_dir("import");
    x.traj = x.dir / "source.h5";
    x.data = x.dir / "source.data";
    REQUIRE(run_slipfork("run " + kScene + " --until 2 --snapshot-every 1 --out " + x.traj.string()) == 0);
    REQUIRE(run_slipfork("export " + x.traj.string() + " --at 2 --format lammps-data -o " + x.data.string()) == 0);
  }
  return x;
}

// Index (0-based) of the `Atoms # sphere` line.
std::size_t atoms_header(const std::vector<std::string>& lines) {
  for (std::size_t k = 0; k < lines.size(); ++k)
    if (lines[k].rfind("Atoms", 0) == 0) return k;
  FAIL("no Atoms line");
  return 0;
}

}  // namespace

TEST_CASE("export, import and export again give the same data file byte for byte", "[import]") {
  const Exported& e = exported();
  const fs::path dir = scratch_dir("import_roundtrip");
  const std::string b = (dir / "b.h5").string(), b_data = (dir / "b.data").string();
  std::string err;
  REQUIRE(run_slipfork("run --from-data " + e.data.string() + " " + kBox + " --until 1 --snapshot-every 1 --out " + b, &err) == 0);
  REQUIRE(run_slipfork("export " + b + " --at 0 --format lammps-data -o " + b_data) == 0);

  const std::string original = read_text(e.data), again = read_text(b_data);
  const auto first_eol = original.find('\n'), again_eol = again.find('\n');
  // Everything but the title line (step, t, X and anchor of the new
  // trajectory) is the same bytes: positions, image flags, diameters,
  // densities, velocities and spins, the box.
  CHECK(original.substr(first_eol) == again.substr(again_eol));
  CHECK(again.substr(0, again_eol).find("step 0, t = 0, plate X = 0, xa0 = 0,") != std::string::npos);
  // the state had velocities worth carrying: some grain moves and spins
  const auto lines = split_lines(original);
  std::size_t v = 0;
  while (lines[v] != "Velocities") ++v;
  const auto grain = fields(lines[v + 2]);
  REQUIRE(grain.size() == 7);
  CHECK(std::stod(grain[1]) != 0.0);
  CHECK(std::stod(grain[4]) != 0.0);

  // Imported again, the re-export is a fixed point, title line included.
  const std::string c = (dir / "c.h5").string(), c_data = (dir / "c.data").string();
  REQUIRE(run_slipfork("run --from-data " + b_data + " " + kBox + " --until 1 --out " + c) == 0);
  REQUIRE(run_slipfork("export " + c + " --at 0 --format lammps-data -o " + c_data) == 0);
  CHECK(read_text(c_data) == again);

  // The file records where it came from, and holds the full configuration.
  {
    h5::QuietErrors quiet;
    h5::Handle file(H5Fopen(b.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "open");
    CHECK(h5::read_string_attribute(file, "from_data") == e.data.string());
    CHECK(h5::read_attribute<std::int64_t>(file, "from_data_size") == static_cast<std::int64_t>(original.size()));
    std::uint64_t fnv = 0xcbf29ce484222325ULL;
    for (const unsigned char ch : original) fnv = (fnv ^ ch) * 0x100000001b3ULL;
    CHECK(h5::read_attribute<std::uint64_t>(file, "from_data_fnv1a") == fnv);
  }
  TrajectoryFile file(b);
  CHECK(file.header().config.grains.n == 200);
  CHECK(file.header().config.box.lx == 8.0);
  const auto state = file.snapshot(0);
  CHECK(state.contact_i.empty());  // history springs zero
  CHECK(state.X == 0.0);
  CHECK(state.anchor0 == 0.0);  // the spring attached unstretched

  // Without a Velocities section the state is at rest: the re-export's
  // velocities are all zero and everything else is unchanged.
  {
    std::vector<std::string> still;
    for (const auto& line : lines) {
      if (line == "Velocities") break;
      still.push_back(line);
    }
    while (!still.empty() && still.back().empty()) still.pop_back();
    const fs::path still_data = dir / "still.data";
    write_lines(still_data, still);
    const std::string d = (dir / "d.h5").string(), d_data = (dir / "d.data").string();
    REQUIRE(run_slipfork("run --from-data " + still_data.string() + " " + kBox + " --until 0.1 --out " + d) == 0);
    REQUIRE(run_slipfork("export " + d + " --at 0 --format lammps-data -o " + d_data) == 0);
    const auto again_lines = split_lines(read_text(d_data));
    REQUIRE(again_lines.size() > still.size());
    for (std::size_t k = 1; k < still.size(); ++k) CHECK(again_lines[k] == still[k]);
    for (std::size_t k = still.size() + 3; k < again_lines.size(); ++k) {
      const auto f = fields(again_lines[k]);
      REQUIRE(f.size() == 7);
      for (std::size_t m = 1; m < 7; ++m) CHECK(f[m] == "0");
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("a run from data continues: driven to t = 2 with a finite series and working slips", "[import]") {
  const Exported& e = exported();
  const fs::path dir = scratch_dir("import_run");
  const std::string t = (dir / "t.h5").string();
  REQUIRE(run_slipfork("run --from-data " + e.data.string() + " " + kBox + " --until 1 --series-every 10 --out " + t) == 0);
  // resumed like any trajectory
  REQUIRE(run_slipfork("run --until 2 --out " + t) == 0);
  const Series s = TrajectoryFile(t).series();
  REQUIRE(s.size() == 41);  // steps 0, 10, ..., 400
  CHECK(s.t.back() == 2.0);
  CHECK(s.X.front() == 0.0);
  CHECK(s.sigma.front() == 0.0);
  for (std::size_t k = 0; k < s.size(); ++k) {
    INFO("row " << k);
    for (const double v : {s.t[k], s.X[k], s.Z[k], s.V_x[k], s.X_a[k], s.sigma[k], s.W[k], s.kinetic_energy[k]})
      REQUIRE(std::isfinite(v));
  }
  CHECK(s.W.front() > 1.0);
  // the drive loads the spring: sigma grows from zero
  CHECK(s.sigma.back() > 0.0);
  // The slip detector on it: the default threshold (1e-4) sees one creep
  // from t = 0; at 1e-3 the plate's first surge (t = 0.05 .. 0.25) stands out.
  std::string out;
  REQUIRE(run_slipfork("slips " + t + " --threshold 0.001", nullptr, &out) == 0);
  const auto rows = split_lines(out);
  const auto slips = detect_slips(s.t, s.V_x, s.X, 1e-3);
  REQUIRE(!slips.empty());
  REQUIRE(rows.size() == slips.size() + 1);
  CHECK(rows[0] == "t_start,t_end,size");
  CHECK(std::stod(fields_csv(rows[1])[0]) == Approx(slips[0].t_start));
  CHECK(std::stod(fields_csv(rows[1])[2]) == Approx(slips[0].size));
  CHECK(slips[0].size > 0);

  SECTION("refusals: an existing file, grains.n, the box") {
    std::string err;
    const auto before = read_text(t);
    CHECK(run_slipfork("run --from-data " + e.data.string() + " " + kBox + " --until 3 --out " + t, &err) == 2);
    CHECK(err.find("not be a resume") != std::string::npos);
    CHECK(read_text(t) == before);
    const std::string u = (dir / "u.h5").string();
    CHECK(run_slipfork("run --from-data " + e.data.string() + " " + kBox + " --set grains.n=100 --until 1 --out " + u, &err) == 2);
    CHECK(err.find("grains.n") != std::string::npos);
    CHECK(run_slipfork("run --from-data " + e.data.string() + " --set box.ly=5 --until 1 --out " + u, &err) == 2);
    CHECK(err.find("box.lx") != std::string::npos);
    CHECK(!fs::exists(u));
    // a --config file that sets a key the file fixes is refused the same way
    const fs::path toml = dir / "scene.toml";
    write_lines(toml, {"[box]", "lx = 8.0", "ly = 5.0", "[plates]", "sphere_mass = 2.0"});
    CHECK(run_slipfork("run --from-data " + e.data.string() + " --config " + toml.string() + " --until 1 --out " + u, &err) == 2);
    CHECK(err.find("plates.sphere_mass") != std::string::npos);
    CHECK(!fs::exists(u));
    // the file's own count is accepted
    CHECK(run_slipfork("run --from-data " + e.data.string() + " " + kBox + " --set grains.n=200 --until 0.1 --out " + u, &err) == 0);
  }
  fs::remove_all(dir);
}

TEST_CASE("bad data files exit 2 naming the line and create no trajectory", "[import]") {
  const Exported& e = exported();
  const fs::path dir = scratch_dir("import_bad");
  const auto good = split_lines(read_text(e.data));
  const std::size_t atoms = atoms_header(good);
  const std::size_t first_grain = atoms + 2, second_grain = atoms + 3;  // ids 1 and 2
  auto grain_field = [&](std::vector<std::string>& lines, std::size_t at, std::size_t field, const std::string& value) {
    auto f = fields(lines[at]);
    f[field] = value;
    lines[at] = join(f);
  };
  // the first bottom-plate sphere: after the grains
  std::size_t first_bottom = first_grain;
  while (fields(good[first_bottom])[1] != "1") ++first_bottom;

  struct Case {
    const char* name;
    std::function<void(std::vector<std::string>&)> edit;
    std::size_t line;  // 0-based index of the line to be named
    const char* says;
  };
  const std::vector<Case> cases = {
      {"missing style comment", [&](auto& l) { l[atoms] = "Atoms"; }, atoms, "# sphere"},
      {"another atom style", [&](auto& l) { l[atoms] = "Atoms # atomic"; }, atoms, "atom style 'atomic'"},
      {"unknown type", [&](auto& l) { grain_field(l, second_grain, 1, "4"); }, second_grain, "unknown atom type 4"},
      {"missing type",
       [&](auto& l) {
         for (std::size_t k = first_grain; k < l.size() && !l[k].empty(); ++k)
           if (fields(l[k])[1] == "1") grain_field(l, k, 1, "3");
       },
       atoms, "no atom of type 1"},
      {"grain below the bottom plate", [&](auto& l) { grain_field(l, second_grain, 6, "-0.25"); }, second_grain,
       "outside the gap"},
      {"grain above the top plate", [&](auto& l) { grain_field(l, second_grain, 6, "1000"); }, second_grain,
       "outside the gap"},
      {"overlap",
       [&](auto& l) {
         const auto g1 = fields(l[first_grain]);
         grain_field(l, second_grain, 4, g1[4]);
         grain_field(l, second_grain, 5, g1[5]);
         grain_field(l, second_grain, 6, std::to_string(std::stod(g1[6]) + 0.05));
       },
       first_grain, "above guard.max_overlap"},
      {"atom count", [&](auto& l) { l[2] = "281 atoms"; }, good.size() - 1, "the header says 281 atoms"},
      {"too few fields",
       [&](auto& l) {
         const auto f = fields(l[second_grain]);
         l[second_grain] = join({f.begin(), f.begin() + 5});
       },
       second_grain, "expected 7 or 10"},
      {"non-number", [&](auto& l) { grain_field(l, second_grain, 4, "abc"); }, second_grain, "'abc' is not a finite number"},
      {"moving bottom plate", [&](auto& l) {
         std::size_t v = 0;
         while (l[v] != "Velocities") ++v;
         l[v + 2 + (first_bottom - first_grain)] = std::to_string(first_bottom - first_grain + 1) + " 0.5 0 0 0 0 0";
       }, 0, "bottom plate is fixed"},
  };
  for (const auto& c : cases) {
    DYNAMIC_SECTION(c.name) {
      auto lines = good;
      c.edit(lines);
      const fs::path data = dir / "bad.data";
      write_lines(data, lines);
      const std::string out = (dir / "never.h5").string();
      std::string err;
      CHECK(run_slipfork("run --from-data " + data.string() + " " + kBox + " --until 1 --out " + out, &err) == 2);
      INFO(err);
      CHECK(err.find(c.says) != std::string::npos);
      if (c.line > 0) CHECK(err.find(data.string() + ":" + std::to_string(c.line + 1) + ":") != std::string::npos);
      else CHECK(err.find(data.string() + ":") != std::string::npos);
      CHECK(!fs::exists(out));
      CHECK(!fs::exists(out + ".new"));
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("a top plate carried many boxes away still round-trips its wrapped positions and image flags", "[import]") {
  const Exported& e = exported();
  TrajectoryFile file(e.traj.string());
  const Config& config = file.header().config;
  const fs::path dir = scratch_dir("import_images");
  for (const int boxes : {-7, -1, 1, 3, 125}) {
    INFO("plate moved by " << boxes << " box lengths");
    Engine engine(config, file.geometry());
    engine.restore(file.snapshot(std::llround(2.0 / config.run.dt)));
    engine.mutable_plate().X += boxes * config.box.lx;  // the same scene, other bits and image flags
    std::ostringstream first;
    write_lammps_data(engine, first);
    const fs::path data = dir / "moved.data";
    {
      std::ofstream out(data, std::ios::binary);
      out << first.str();
    }
    const LammpsData parsed = read_lammps_data(data.string());
    const Config c = config_for_data(parsed, config, {});
    const Engine imported = engine_from_data(parsed, c);
    std::ostringstream again;
    write_lammps_data(imported, again);
    const std::string a = first.str(), b = again.str();
    CHECK(a.substr(a.find('\n')) == b.substr(b.find('\n')));
    CHECK(imported.plate().X == 0.0);
  }
  fs::remove_all(dir);
}
