#include "engine/config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <variant>

#include <toml++/toml.h>

namespace slipfork {
namespace {

using IntRef = std::int64_t& (*)(Config&);
using NumRef = double& (*)(Config&);
// A string key: the index of its value in `names`.
struct ChoiceRef {
  int (*get)(const Config&);
  void (*set)(Config&, int);
  std::vector<std::string> names;
};

// One entry per key: where the value lives, its range and its documentation.
struct KeyEntry {
  KeyInfo info;
  std::variant<IntRef, NumRef, ChoiceRef> ref;
  double min;
  bool min_exclusive;
  double max;  // inclusive
};

constexpr double kInf = std::numeric_limits<double>::infinity();

const std::vector<KeyEntry>& entries() {
  static const std::vector<KeyEntry> table = {
      {{"seed", "integer", "seed of every random choice in the preparation"},
       IntRef([](Config& c) -> std::int64_t& { return c.seed; }), 0, false, kInf},
      {{"grains.n", "integer", "number of grains"},
       IntRef([](Config& c) -> std::int64_t& { return c.grains.n; }), 1, false, 1e7},
      {{"grains.polydispersity", "number", "delta: diameters uniform in [1-delta, 1+delta], mass ~ d^3"},
       NumRef([](Config& c) -> double& { return c.grains.polydispersity; }), 0, false, 0.5},
      {{"box.lx", "number", "periodic box length in x"},
       NumRef([](Config& c) -> double& { return c.box.lx; }), 0, true, kInf},
      {{"box.ly", "number", "periodic box length in y"},
       NumRef([](Config& c) -> double& { return c.box.ly; }), 0, true, kInf},
      {{"box.lz", "number", "height of the preparation gap between plate centres (0: from prep.packing)"},
       NumRef([](Config& c) -> double& { return c.box.lz; }), 0, false, kInf},
      {{"contact.kn", "number", "normal spring constant k_n"},
       NumRef([](Config& c) -> double& { return c.contact.kn; }), 0, true, kInf},
      {{"contact.kt", "number", "tangential spring constant k_t (0: 2/7 k_n)"},
       NumRef([](Config& c) -> double& { return c.contact.kt; }), 0, false, kInf},
      {{"contact.gamma_n", "number", "normal damping gamma_n"},
       NumRef([](Config& c) -> double& { return c.contact.gamma_n; }), 0, false, kInf},
      {{"contact.gamma_t", "number", "tangential damping gamma_t"},
       NumRef([](Config& c) -> double& { return c.contact.gamma_t; }), 0, false, kInf},
      {{"contact.mu", "number", "Coulomb friction coefficient"},
       NumRef([](Config& c) -> double& { return c.contact.mu; }), 0, false, kInf},
      {{"load.p0", "number", "normal pressure P0 on the top plate"},
       NumRef([](Config& c) -> double& { return c.load.p0; }), 0, false, kInf},
      {{"drive.kd", "number", "drive spring stiffness k_d"},
       NumRef([](Config& c) -> double& { return c.drive.kd; }), 0, false, kInf},
      {{"drive.vd", "number", "drive velocity v_d of the spring anchor"},
       NumRef([](Config& c) -> double& { return c.drive.vd; }), -kInf, false, kInf},
      {{"plates.spacing", "number", "lattice spacing of the glued plate spheres"},
       NumRef([](Config& c) -> double& { return c.plates.spacing; }), 0, true, kInf},
      {{"plates.jitter", "number", "plate spheres displaced uniformly by +-jitter/2 in x and y"},
       NumRef([](Config& c) -> double& { return c.plates.jitter; }), 0, false, kInf},
      {{"plates.diameter", "number", "diameter of the plate spheres"},
       NumRef([](Config& c) -> double& { return c.plates.diameter; }), 0, true, kInf},
      {{"plates.sphere_mass", "number", "mass of one plate sphere (top plate mass = sum)"},
       NumRef([](Config& c) -> double& { return c.plates.sphere_mass; }), 0, true, kInf},
      {{"plates.bottom", "string",
        "the bottom plate: \"fixed\", or \"loaded\" (a rigid body free in z only, pushed up by P0 Lx Ly)"},
       ChoiceRef{[](const Config& c) { return static_cast<int>(c.plates.bottom); },
                 [](Config& c, int v) { c.plates.bottom = static_cast<BottomPlateMode>(v); },
                 {"fixed", "loaded"}},
       0, false, kInf},
      {{"run.dt", "number", "time step"},
       NumRef([](Config& c) -> double& { return c.run.dt; }), 0, true, kInf},
      {{"slips.threshold", "number", "top-plate velocity V_x above which a slip is under way"},
       NumRef([](Config& c) -> double& { return c.slips.threshold; }), 0, true, kInf},
      {{"neighbour.skin", "number", "Verlet skin of the neighbour list"},
       NumRef([](Config& c) -> double& { return c.neighbour.skin; }), 0, true, kInf},
      {{"prep.packing", "number", "volume fraction of the random initial placement"},
       NumRef([](Config& c) -> double& { return c.prep.packing; }), 0, true, 0.35},
      {{"prep.ke_per_grain", "number", "compression ends when kinetic energy per grain is below this"},
       NumRef([](Config& c) -> double& { return c.prep.ke_per_grain; }), 0, true, kInf},
      {{"prep.max_time", "number", "longest compression before the preparation gives up"},
       NumRef([](Config& c) -> double& { return c.prep.max_time; }), 0, true, kInf},
      {{"prep.damping", "number", "viscous damping rate on grains and plate during the compression only"},
       NumRef([](Config& c) -> double& { return c.prep.damping; }), 0, false, kInf},
      {{"guard.max_overlap", "number", "stop when an overlap exceeds this fraction of the pair's mean diameter"},
       NumRef([](Config& c) -> double& { return c.guard.max_overlap; }), 0, true, 1.0},
  };
  return table;
}

const KeyEntry* find_entry(const std::string& name) {
  for (const auto& e : entries())
    if (e.info.name == name) return &e;
  return nullptr;
}

std::string format_number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  // TOML needs a '.' or exponent to read a float; keep integers-valued doubles floats.
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

// Sets one key from a TOML node, checking type and range.
void assign(Config& config, const KeyEntry& entry, const toml::node& node, const std::string& origin) {
  const std::string& key = entry.info.name;
  double as_double = 0;
  if (const auto* choice = std::get_if<ChoiceRef>(&entry.ref)) {
    const auto& names = choice->names;
    std::string expected;
    for (const auto& name : names) expected += (expected.empty() ? "\"" : " or \"") + name + "\"";
    const auto v = node.value_exact<std::string>();
    const auto it = v ? std::find(names.begin(), names.end(), *v) : names.end();
    if (it == names.end()) throw InputError(origin + ": key '" + key + "' must be " + expected);
    choice->set(config, static_cast<int>(it - names.begin()));
    return;
  }
  if (std::holds_alternative<IntRef>(entry.ref)) {
    auto v = node.value_exact<std::int64_t>();
    if (!v) throw InputError(origin + ": key '" + key + "' must be an integer");
    std::get<IntRef>(entry.ref)(config) = *v;
    as_double = static_cast<double>(*v);
  } else {
    std::optional<double> v;
    if (node.is_floating_point()) v = node.value_exact<double>();
    else if (node.is_integer()) v = static_cast<double>(*node.value_exact<std::int64_t>());
    if (!v) throw InputError(origin + ": key '" + key + "' must be a number");
    if (!std::isfinite(*v)) throw InputError(origin + ": key '" + key + "' must be finite");
    std::get<NumRef>(entry.ref)(config) = *v;
    as_double = *v;
  }
  const bool below = entry.min_exclusive ? as_double <= entry.min : as_double < entry.min;
  if (below || as_double > entry.max) {
    std::ostringstream msg;
    msg << origin << ": key '" << key << "' = " << as_double << " is out of range: expected "
        << (entry.min_exclusive ? "> " : ">= ") << entry.min;
    if (entry.max < kInf) msg << " and <= " << entry.max;
    throw InputError(msg.str());
  }
}

void apply_table(Config& config, const toml::table& table, const std::string& prefix,
                 const std::string& origin) {
  for (const auto& [k, node] : table) {
    const std::string name = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = node.as_table()) {
      apply_table(config, *sub, name, origin);
      continue;
    }
    const KeyEntry* entry = find_entry(name);
    if (!entry) throw InputError(origin + ": unknown key '" + name + "' (see docs/configuration.md)");
    assign(config, *entry, node, origin);
  }
}

toml::table parse_toml(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& err) {
    std::ostringstream msg;
    msg << origin << ":" << err.source().begin.line << ": not valid TOML: " << err.description();
    throw InputError(msg.str());
  }
}

}  // namespace

const std::vector<KeyInfo>& config_keys() {
  static const std::vector<KeyInfo> keys = [] {
    std::vector<KeyInfo> out;
    for (const auto& e : entries()) out.push_back(e.info);
    return out;
  }();
  return keys;
}

Config parse_config_text(const std::string& toml_text, const std::string& origin, bool stored) {
  Config config;
  if (stored) config.plates.bottom = BottomPlateMode::Fixed;  // a file written before the key existed
  apply_table(config, parse_toml(toml_text, origin), "", origin);
  validate(config);
  return config;
}

Config load_config(const std::string& toml_path, const std::vector<std::string>& overrides, const std::string& overrides_origin) {
  Config config;
  if (!toml_path.empty()) {
    std::ifstream in(toml_path);
    if (!in) throw InputError(toml_path + ": cannot read the configuration file");
    std::stringstream text;
    text << in.rdbuf();
    apply_table(config, parse_toml(text.str(), toml_path), "", toml_path);
  }
  for (const auto& item : overrides) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError(overrides_origin + " '" + item + "': expected KEY=VALUE");
    const std::string key = item.substr(0, eq);
    const KeyEntry* entry = find_entry(key);
    if (!entry) throw InputError(overrides_origin + ": unknown key '" + key + "' (see docs/configuration.md)");
    std::string value = item.substr(eq + 1);
    // a string key takes its value bare too: plates.bottom=loaded
    if (std::holds_alternative<ChoiceRef>(entry->ref) && value.find('"') == std::string::npos) value = '"' + value + '"';
    const auto table = parse_toml("value = " + value, overrides_origin + " " + key);
    assign(config, *entry, *table.get("value"), overrides_origin);
  }
  validate(config);
  return config;
}

std::string to_toml(const Config& config) {
  Config resolved = config;
  resolved.contact.kt = config.kt_resolved();
  std::ostringstream out;
  std::string section;
  for (const auto& e : entries()) {
    const auto dot = e.info.name.find('.');
    const std::string sec = dot == std::string::npos ? "" : e.info.name.substr(0, dot);
    const std::string leaf = dot == std::string::npos ? e.info.name : e.info.name.substr(dot + 1);
    if (sec != section) {
      out << "\n[" << sec << "]\n";
      section = sec;
    }
    out << leaf << " = ";
    if (const auto* choice = std::get_if<ChoiceRef>(&e.ref)) out << '"' << choice->names[choice->get(resolved)] << '"';
    else if (std::holds_alternative<IntRef>(e.ref)) out << std::get<IntRef>(e.ref)(resolved);
    else out << format_number(std::get<NumRef>(e.ref)(resolved));
    out << "\n";
  }
  return out.str();
}

std::vector<std::string> differing_keys(const Config& a, const Config& b) {
  Config ra = a, rb = b;
  ra.contact.kt = a.kt_resolved();
  rb.contact.kt = b.kt_resolved();
  std::vector<std::string> out;
  for (const auto& e : entries()) {
    bool same;
    if (const auto* choice = std::get_if<ChoiceRef>(&e.ref)) same = choice->get(ra) == choice->get(rb);
    else if (std::holds_alternative<IntRef>(e.ref)) same = std::get<IntRef>(e.ref)(ra) == std::get<IntRef>(e.ref)(rb);
    else same = std::get<NumRef>(e.ref)(ra) == std::get<NumRef>(e.ref)(rb);
    if (!same) out.push_back(e.info.name);
  }
  return out;
}

std::optional<double> numeric_value(const Config& config, const std::string& key) {
  Config resolved = config;
  resolved.contact.kt = config.kt_resolved();
  for (const auto& e : entries()) {
    if (e.info.name != key) continue;
    if (std::holds_alternative<IntRef>(e.ref)) return static_cast<double>(std::get<IntRef>(e.ref)(resolved));
    if (std::holds_alternative<NumRef>(e.ref)) return std::get<NumRef>(e.ref)(resolved);
    return std::nullopt;
  }
  return std::nullopt;
}

void validate(const Config& c) {
  // The neighbour stencil needs at least three cells across each periodic
  // direction, so a pair is never found through two images.
  const double d_max = std::max(1.0 + c.grains.polydispersity, c.plates.diameter);
  const double cell = d_max + c.neighbour.skin;
  if (c.box.lx < 3 * cell)
    throw InputError("key 'box.lx' = " + format_number(c.box.lx) + " is too small: expected >= " +
                     format_number(3 * cell) + " (three neighbour cells of largest diameter + skin)");
  if (c.box.ly < 3 * cell)
    throw InputError("key 'box.ly' = " + format_number(c.box.ly) + " is too small: expected >= " +
                     format_number(3 * cell) + " (three neighbour cells of largest diameter + skin)");
  if (c.plates.jitter >= c.plates.spacing)
    throw InputError("key 'plates.jitter' must be below plates.spacing");
  if (c.box.lz > 0) {
    // Grain centres live in [rp + r, lz - rp - r]; random placement jams above
    // packing ~0.35, so more grains than that do not fit the gap.
    const double mean_volume = std::numbers::pi / 6.0 * (1.0 + c.grains.polydispersity * c.grains.polydispersity);
    const double free_height = c.box.lz - c.plates.diameter - 1.0 - c.grains.polydispersity;
    const double capacity = free_height > 0 ? 0.35 * c.box.lx * c.box.ly * free_height / mean_volume : 0.0;
    if (static_cast<double>(c.grains.n) > capacity)
      throw InputError("key 'grains.n' = " + std::to_string(c.grains.n) +
                       " does not fit the box: at most " + std::to_string(static_cast<long long>(capacity)) +
                       " grains fit box.lx x box.ly x box.lz at random packing 0.35");
  }
}

}  // namespace slipfork
