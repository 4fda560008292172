// The scene configuration: every SPEC value is a key, parsed once into this
// validated struct; everything downstream takes the struct.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <optional>
#include <string>
#include <vector>

#include "base/errors.hpp"

namespace slipfork {

// How the bottom plate moves: held fixed (infinite mass), or a second rigid
// body free in z only, pushed up by the normal load P0 Lx Ly.
enum class BottomPlateMode { Fixed, Loaded };

struct Config {
  std::int64_t seed = 1;  // every random choice of the preparation comes from it
  struct {
    std::int64_t n = 1000;
    double polydispersity = 0.0;  // diameters uniform in [1-delta, 1+delta]
  } grains;
  struct {
    double lx = 20.0;
    double ly = 5.0;
    double lz = 0.0;  // height of the preparation gap; 0 = from prep.packing
  } box;
  struct {
    double kn = 1350.0;
    double kt = 0.0;  // 0 = 2/7 kn (resolved in validate())
    double gamma_n = 7.4;
    double gamma_t = 0.0;
    double mu = 0.5;
  } contact;
  struct {
    double p0 = 1.0;
  } load;
  struct {
    double kd = 1.0;
    double vd = 0.01;
  } drive;
  struct {
    double spacing = 1.0;   // lattice spacing of the plate spheres
    double jitter = 0.1;    // each sphere displaced uniformly by +-jitter/2 in x and y
    double diameter = 1.0;  // plate sphere diameter
    double sphere_mass = 1.0;
    BottomPlateMode bottom = BottomPlateMode::Loaded;  // a plate's mass is the sum of its spheres'
  } plates;
  struct {
    double dt = 5e-3;
  } run;
  struct {
    double threshold = 1e-4;
  } slips;
  struct {
    double skin = 0.3;
  } neighbour;
  struct {
    double packing = 0.3;        // volume fraction of the random initial placement
    double ke_per_grain = 1e-10; // compression ends below this kinetic energy per grain
    double max_time = 5000.0;    // give up compressing after this long
    double damping = 1.0;        // viscous damping rate on every body during compression only
  } prep;
  struct {
    double max_overlap = 0.1;  // stop when an overlap exceeds this fraction of the pair's mean diameter
  } guard;

  // Derived quantities, the same for every consumer.
  double kt_resolved() const { return contact.kt > 0 ? contact.kt : contact.kn * 2.0 / 7.0; }
};

struct KeyInfo {
  std::string name;
  std::string type;  // "integer", "number" or "string" (its doc names the values)
  std::string doc;
};
const std::vector<KeyInfo>& config_keys();

// Parses a TOML file (may be empty path) and KEY=VALUE overrides (VALUE in
// TOML, a string key's bare too) into a validated Config. Throws InputError
// naming the key, and the file or `overrides_origin` (where the overrides
// came from: the command line passes its flag).
Config load_config(const std::string& toml_path, const std::vector<std::string>& overrides,
                   const std::string& overrides_origin = "override");
// Parses TOML text (a job's [scene], or as stored in a trajectory file). In
// stored text (`stored`), a key the text lacks takes the value that matches
// files written before the key existed (plates.bottom: "fixed"), whatever
// today's default; elsewhere it takes today's default.
Config parse_config_text(const std::string& toml_text, const std::string& origin, bool stored = false);
// Every key with its resolved value; doubles with 17 significant digits so the
// text round-trips exactly.
std::string to_toml(const Config& config);
// Keys whose values differ between two configurations.
std::vector<std::string> differing_keys(const Config& a, const Config& b);
// The value of a numeric key (integer or number, kt resolved); none for an
// unknown key or a string one.
std::optional<double> numeric_value(const Config& config, const std::string& key);
// Throws InputError for out-of-range values; also checks the scene fits the box.
void validate(const Config& config);

}  // namespace slipfork
