#include "engine/trajectory_file.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <functional>

#include "engine/engine.hpp"
#include "engine/hdf5_util.hpp"
#include "engine/snapshot.hpp"

namespace slipfork {
namespace {

using h5::Handle;

template <class F>
void for_each_series_column(Series& s, F&& f) {
  f("t", s.t);
  f("X", s.X);
  f("Z", s.Z);
  f("V_x", s.V_x);
  f("X_a", s.X_a);
  f("sigma", s.sigma);
  f("W", s.W);
  f("kinetic_energy", s.kinetic_energy);
}

Handle open_file(const std::string& path) {
  h5::QuietErrors quiet;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(path + ": no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path + ": not an HDF5 file (expected a slipfork trajectory)");
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) throw InputError(path + ": cannot be read as HDF5 (truncated or damaged)");
  return Handle(id, H5Fclose, "open " + path);
}

}  // namespace

std::string code_version() { return SLIPFORK_VERSION; }

std::string snapshot_name(std::int64_t step) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "step_%012lld", static_cast<long long>(step));
  return buf;
}

void Series::record(const Engine& e) {
  step.push_back(e.step_count());
  t.push_back(e.time());
  X.push_back(e.plate().X);
  Z.push_back(e.plate().Z);
  V_x.push_back(e.plate().VX);
  X_a.push_back(e.anchor());
  sigma.push_back(e.shear_stress());
  W.push_back(e.width());
  kinetic_energy.push_back(e.kinetic_energy());
}

void Series::clear() { keep_until(-1); }

void Series::keep_until(std::int64_t last_step) {
  const auto n = static_cast<std::size_t>(std::upper_bound(step.begin(), step.end(), last_step) - step.begin());
  step.resize(n);
  for_each_series_column(*this, [n](const char*, std::vector<double>& v) { v.resize(n); });
}

TrajectoryFile::TrajectoryFile(const std::string& path) : path_(path) {
  Handle file = open_file(path);
  h5::QuietErrors quiet;
  try {
    if (h5::read_string_attribute(file, "format") != kTrajectoryFormat) throw h5::Error("format");
  } catch (const h5::Error&) {
    throw InputError(path + ": not a slipfork trajectory file (no 'format' = '" + kTrajectoryFormat + "')");
  }
  try {
    header_.format_version = h5::read_attribute<std::int32_t>(file, "format_version");
    header_.code_version = h5::read_string_attribute(file, "code_version");
    header_.config_text = h5::read_string_attribute(file, "config");
    header_.snapshot_every = h5::read_attribute<std::int64_t>(file, "snapshot_every");
    header_.series_every = h5::read_attribute<std::int64_t>(file, "series_every");
  } catch (const h5::Error& e) {
    throw InputError(path + ": damaged trajectory header (" + e.what() + ")");
  }
  if (header_.format_version != kTrajectoryFormatVersion)
    throw InputError(path + ": trajectory format version " + std::to_string(header_.format_version) +
                     ", this slipfork reads version " + std::to_string(kTrajectoryFormatVersion));
  header_.config = parse_config_text(header_.config_text, path + " (stored configuration)");
}

std::vector<std::int64_t> TrajectoryFile::snapshot_steps() const {
  Handle file = open_file(path_);
  h5::QuietErrors quiet;
  Handle group = h5::open_group(file, "snapshots");
  std::vector<std::int64_t> steps;
  for (const auto& name : h5::children(group))
    if (name.rfind("step_", 0) == 0) steps.push_back(std::stoll(name.substr(5)));
  std::sort(steps.begin(), steps.end());
  return steps;
}

DynamicState TrajectoryFile::snapshot(std::int64_t step) const {
  Handle file = open_file(path_);
  try {
    h5::QuietErrors quiet;
    Handle group = h5::open_group(file, "snapshots/" + snapshot_name(step));
    DynamicState s = read_snapshot(group);
    if (s.step != step) throw DamagedSnapshot("step attribute does not match its name");
    return s;
  } catch (const h5::Error& e) {
    throw DamagedSnapshot(e.what());
  }
}

SceneGeometry TrajectoryFile::geometry() const {
  Handle file = open_file(path_);
  try {
    h5::QuietErrors quiet;
    return read_geometry(h5::open_group(file, "scene"));
  } catch (const h5::Error& e) {
    throw DamagedSnapshot(e.what());
  }
}

DynamicState TrajectoryFile::latest_intact_snapshot(std::int64_t max_step) const {
  const auto steps = snapshot_steps();
  bool skipped = false;
  for (auto it = steps.rbegin(); it != steps.rend(); ++it) {
    if (*it > max_step) continue;
    try {
      DynamicState state = snapshot(*it);
      if (skipped)
        std::fprintf(stderr, "%s: using the previous intact snapshot, step %lld (t = %g)\n", path_.c_str(),
                     static_cast<long long>(*it), static_cast<double>(*it) * header_.config.run.dt);
      return state;
    } catch (const DamagedSnapshot& e) {
      std::fprintf(stderr, "%s: snapshot at step %lld (t = %g) is damaged (%s); refusing it\n", path_.c_str(),
                   static_cast<long long>(*it), static_cast<double>(*it) * header_.config.run.dt, e.what());
      skipped = true;
    }
  }
  throw InputError(path_ + ": no intact snapshot at or before step " + std::to_string(max_step));
}

SceneGeometry TrajectoryFile::intact_geometry() const {
  try {
    return geometry();
  } catch (const DamagedSnapshot& e) {
    throw InputError(path_ + ": the scene geometry is damaged (" + e.what() + ")");
  }
}

Series TrajectoryFile::series() const {
  Handle file = open_file(path_);
  h5::QuietErrors quiet;
  Handle group = h5::open_group(file, "series");
  Series s;
  s.step = h5::read_vector<std::int64_t>(group, "step");
  for_each_series_column(s, [&group](const char* name, std::vector<double>& v) { v = h5::read_vector<double>(group, name); });
  return s;
}

namespace {

void append_rows_and_snapshot(hid_t file, std::int64_t keep_until_step, const Series& rows,
                              const DynamicState& snapshot) {
  Handle snapshots = h5::open_group(file, "snapshots");
  for (const auto& name : h5::children(snapshots))
    if (name.rfind("step_", 0) == 0 && std::stoll(name.substr(5)) > keep_until_step)
      H5Ldelete(snapshots, name.c_str(), H5P_DEFAULT);
  Handle series = h5::open_group(file, "series");
  const auto steps = h5::read_vector<std::int64_t>(series, "step");
  const auto keep = static_cast<std::size_t>(std::upper_bound(steps.begin(), steps.end(), keep_until_step) - steps.begin());
  Series copy = rows;
  if (keep < steps.size()) {
    h5::truncate(series, "step", keep);
    for_each_series_column(copy, [&](const char* name, std::vector<double>&) { h5::truncate(series, name, keep); });
  }
  h5::append_vector(series, "step", copy.step);
  for_each_series_column(copy, [&](const char* name, std::vector<double>& v) { h5::append_vector(series, name, v); });
  write_snapshot(h5::create_group(snapshots, snapshot_name(snapshot.step)), snapshot);
}

}  // namespace

void TrajectoryFile::create(const std::string& path, const TrajectoryHeader& header, const SceneGeometry& geometry,
                            const Series& rows, const DynamicState& snapshot) {
  h5::write_atomically(path, false, [&](hid_t file) {
    h5::write_string_attribute(file, "format", kTrajectoryFormat);
    h5::write_attribute<std::int32_t>(file, "format_version", kTrajectoryFormatVersion);
    h5::write_string_attribute(file, "code_version", code_version());
    h5::write_string_attribute(file, "config", header.config_text);
    h5::write_attribute(file, "snapshot_every", header.snapshot_every);
    h5::write_attribute(file, "series_every", header.series_every);
    write_geometry(h5::create_group(file, "scene"), geometry);
    h5::create_group(file, "snapshots");
    Handle series = h5::create_group(file, "series");
    h5::create_extendible<std::int64_t>(series, "step");
    Series empty;
    for_each_series_column(empty, [&series](const char* name, std::vector<double>&) {
      h5::create_extendible<double>(series, name);
    });
    append_rows_and_snapshot(file, snapshot.step, rows, snapshot);
  });
}

void TrajectoryFile::append(const std::string& path, std::int64_t keep_until_step, const Series& rows,
                            const DynamicState& snapshot) {
  h5::write_atomically(path, true, [&](hid_t file) { append_rows_and_snapshot(file, keep_until_step, rows, snapshot); });
}

}  // namespace slipfork
