#include "storage/trajectory_file.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>

#include "engine/engine.hpp"
#include "storage/hdf5_util.hpp"
#include "storage/snapshot.hpp"

#include <chrono>
#include <limits>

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

// The column that files written before it existed lack: written with every
// new row, read (and checksummed) where the file has it.
constexpr const char* kBottomColumn = "Z_bottom";

Handle open_file(const std::string& path) { return h5::open_read_only(path, "a slipfork trajectory"); }

std::string segment_name(std::int64_t step) { return snapshot_name(step) + ".h5"; }

// An append with this many segments, and more than the file gathered before,
// gathers them into the main file (TrajectoryFile::compact).
constexpr std::size_t kCompactAfter = 64;
// Chunks of a compacted file's series: a long run's rows.
constexpr hsize_t kSeriesChunk = 4096;
std::string segment_path(const std::string& path, const std::string& name) { return h5::segment_dir(path) + "/" + name; }

std::uint64_t fnv1a(std::uint64_t h, const void* data, std::size_t n) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (std::size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 0x100000001b3ULL;
  return h;
}

// FNV-1a over every row of every column (the rows of one file).
std::uint64_t series_checksum(const Series& rows) {
  Series copy = rows;
  std::uint64_t h = fnv1a(0xcbf29ce484222325ULL, copy.step.data(), copy.step.size() * sizeof(std::int64_t));
  for_each_series_column(copy, [&h](const char*, std::vector<double>& v) { h = fnv1a(h, v.data(), v.size() * sizeof(double)); });
  if (!copy.Z_bottom.empty()) h = fnv1a(h, copy.Z_bottom.data(), copy.Z_bottom.size() * sizeof(double));
  const std::uint64_t n = copy.step.size();
  return fnv1a(h, &n, sizeof n);
}

// What the main file says about the parts: its own snapshot steps, the
// trajectory id its segments carry (0: a version-1 file, none), and the
// segment that is a whole version-1 file (holding several snapshots).
struct MainInfo {
  std::vector<std::int64_t> steps;
  std::uint64_t id = 0;
  std::string base;
  std::int64_t gathered = 0;  // snapshots the last compaction gathered (attribute `gathered`; 0: none)
  std::int64_t min_step() const { return steps.empty() ? std::numeric_limits<std::int64_t>::min() : steps.front(); }
  std::int64_t max_step() const { return steps.empty() ? std::numeric_limits<std::int64_t>::min() : steps.back(); }
};

std::vector<std::int64_t> steps_in(hid_t file) {
  Handle group = h5::open_group(file, "snapshots");
  std::vector<std::int64_t> steps;
  for (const auto& name : h5::children(group))
    if (name.rfind("step_", 0) == 0) steps.push_back(std::stoll(name.substr(5)));
  std::sort(steps.begin(), steps.end());
  return steps;
}

MainInfo main_info(hid_t file) {
  h5::QuietErrors quiet;
  MainInfo info;
  info.steps = steps_in(file);
  if (H5Aexists(file, "trajectory_id") > 0) info.id = h5::read_attribute<std::uint64_t>(file, "trajectory_id");
  if (H5Aexists(file, "base_segment") > 0) info.base = h5::read_string_attribute(file, "base_segment");
  if (H5Aexists(file, "gathered") > 0) info.gathered = h5::read_attribute<std::int64_t>(file, "gathered");
  return info;
}

// The segment files' steps, ascending (names step_NNNNNNNNNNNN.h5 only).
std::vector<std::int64_t> segment_steps(const std::string& path) { return h5::numbered_files(h5::segment_dir(path), "step_"); }

// The committed segments: those older than the main file's own snapshot (a
// link made by a write that was killed before its commit names the main
// file's own step, and is ignored).
std::vector<std::int64_t> committed_segments(const std::string& path, const MainInfo& info) {
  auto steps = segment_steps(path);
  steps.erase(std::remove_if(steps.begin(), steps.end(), [&](std::int64_t s) { return s >= info.min_step(); }), steps.end());
  return steps;
}

// Opens a segment; DamagedSnapshot when it cannot be read or belongs to
// another trajectory.
Handle open_segment(const std::string& path, const std::string& name, const MainInfo& info) {
  const std::string file = segment_path(path, name);
  Handle h;
  try {
    h = open_file(file);
  } catch (const InputError& e) {
    throw DamagedSnapshot(e.what());
  }
  if (name != info.base) {
    h5::QuietErrors quiet;
    const std::uint64_t id = H5Aexists(h, "trajectory_id") > 0 ? h5::read_attribute<std::uint64_t>(h, "trajectory_id") : 0;
    if (id != info.id) throw DamagedSnapshot(file + " belongs to another trajectory (its id differs from " + path + "'s)");
  }
  return h;
}

Series read_rows(hid_t file) {
  Handle group = h5::open_group(file, "series");
  Series s;
  s.step = h5::read_vector<std::int64_t>(group, "step");
  for_each_series_column(s, [&group](const char* name, std::vector<double>& v) { v = h5::read_vector<double>(group, name); });
  if (h5::exists(group, kBottomColumn)) s.Z_bottom = h5::read_vector<double>(group, kBottomColumn);
  if (H5Aexists(group, "checksum") > 0 && h5::read_attribute<std::uint64_t>(group, "checksum") != series_checksum(s))
    throw h5::Error("series checksum mismatch");
  return s;
}

std::uint64_t new_trajectory_id() {
  std::random_device device;
  std::uint64_t id = (static_cast<std::uint64_t>(device()) << 32) ^ device() ^
                     static_cast<std::uint64_t>(::getpid()) ^
                     static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  return id == 0 ? 1 : id;
}


}  // namespace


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
  Z_bottom.push_back(e.bottom_height());
}

void Series::clear() { keep_until(-1); }

void Series::keep_until(std::int64_t last_step) {
  const auto n = static_cast<std::size_t>(std::upper_bound(step.begin(), step.end(), last_step) - step.begin());
  step.resize(n);
  for_each_series_column(*this, [n](const char*, std::vector<double>& v) { v.resize(n); });
  Z_bottom.resize(std::min(n, Z_bottom.size()));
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
  if (header_.format_version != 1 && header_.format_version != kTrajectoryFormatVersion)
    throw InputError(path + ": trajectory format version " + std::to_string(header_.format_version) +
                     ", this slipfork reads versions 1 and " + std::to_string(kTrajectoryFormatVersion));
  header_.config = parse_config_text(header_.config_text, path + " (stored configuration)", true);
  if (H5Aexists(file, "previous_step") > 0) {
    const auto previous = h5::read_attribute<std::int64_t>(file, "previous_step");
    const std::string base = H5Aexists(file, "base_segment") > 0 ? h5::read_string_attribute(file, "base_segment") : "";
    struct stat st {};
    const bool found = ::stat(segment_path(path, segment_name(previous)).c_str(), &st) == 0 ||
                       (!base.empty() && ::stat(segment_path(path, base).c_str(), &st) == 0);
    if (!found)  // a warning, not a refusal: the newest snapshot is still whole and usable
      std::fprintf(stderr,
                   "%s: warning: its earlier snapshots are missing (no %s): a trajectory is %s together with the folder "
                   "%s; copy or move both\n",
                   path.c_str(), segment_path(path, segment_name(previous)).c_str(), path.c_str(), h5::segment_dir(path).c_str());
  }
}

std::vector<std::int64_t> TrajectoryFile::snapshot_steps() const {
  Handle file = open_file(path_);
  h5::QuietErrors quiet;
  const MainInfo info = main_info(file);
  std::vector<std::int64_t> steps;
  for (const auto seg : committed_segments(path_, info)) {
    if (segment_name(seg) != info.base) {
      steps.push_back(seg);
      continue;
    }
    try {  // a whole version-1 file: all its snapshots
      Handle base = open_file(segment_path(path_, info.base));
      for (const auto s : steps_in(base))
        if (s < info.min_step()) steps.push_back(s);
    } catch (const std::exception&) {
      steps.push_back(seg);  // unreadable: listed, and refused as damaged when read
    }
  }
  steps.insert(steps.end(), info.steps.begin(), info.steps.end());
  std::sort(steps.begin(), steps.end());
  steps.erase(std::unique(steps.begin(), steps.end()), steps.end());
  return steps;
}

namespace {

// The file holding the snapshot at `step`, given the main file's info and its
// committed segments: "" for the main file, else a segment's name.
std::string location(const MainInfo& info, const std::vector<std::int64_t>& segments, std::int64_t step) {
  if (std::binary_search(info.steps.begin(), info.steps.end(), step)) return "";
  if (std::binary_search(segments.begin(), segments.end(), step)) return segment_name(step);
  if (!info.base.empty()) return info.base;
  throw DamagedSnapshot("no snapshot at step " + std::to_string(step));
}

}  // namespace

std::string TrajectoryFile::locate(std::int64_t step) const {
  Handle file = open_file(path_);
  h5::QuietErrors quiet;
  const MainInfo info = main_info(file);
  return location(info, committed_segments(path_, info), step);
}

std::uint64_t TrajectoryFile::current_id() const {
  try {
    Handle file = open_file(path_);
    h5::QuietErrors quiet;
    return main_info(file).id;
  } catch (const std::exception&) {
    return 0;
  }
}

// A compaction (by the process driving the trajectory) replaces the main
// file and removes the segments a reader may be about to open: a read that
// fails while the trajectory's id changed is read again from the new file.
DynamicState TrajectoryFile::snapshot(std::int64_t step) const {
  for (int attempt = 0;; ++attempt) {
    const std::uint64_t id = current_id();
    try {
      return snapshot_once(step);
    } catch (const DamagedSnapshot&) {
      if (attempt < 3 && current_id() != id) continue;
      throw;
    }
  }
}

DynamicState TrajectoryFile::snapshot_once(std::int64_t step) const {
  const std::string where = locate(step);
  Handle file;
  if (where.empty()) {
    file = open_file(path_);
  } else {
    Handle main = open_file(path_);
    file = open_segment(path_, where, main_info(main));
  }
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
  for (int attempt = 0;; ++attempt) {
    const std::uint64_t id = current_id();
    bool complete = true;
    Series rows = series_once(attempt < 3, complete);
    if (complete || current_id() == id) return rows;
  }
}

Series TrajectoryFile::series_once(bool may_retry, bool& complete) const {
  Handle file = open_file(path_);
  h5::QuietErrors quiet;
  const MainInfo info = main_info(file);
  Series all;
  // rows without the bottom column (files from before it): a fixed bottom at
  // its plate's height, read from the scene only when such rows come
  std::optional<double> fixed_bottom;
  auto bottom_of_old_rows = [&]() {
    if (!fixed_bottom) {
      try {
        fixed_bottom = bottom_plate_height(geometry());
      } catch (const DamagedSnapshot&) {
        fixed_bottom = std::numeric_limits<double>::quiet_NaN();  // the scene is damaged
      }
    }
    return *fixed_bottom;
  };
  auto take = [&](const Series& rows) {
    const double old_bottom = rows.Z_bottom.empty() ? bottom_of_old_rows() : 0.0;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      if (!all.step.empty() && rows.step[k] <= all.step.back()) continue;
      all.step.push_back(rows.step[k]);
      all.t.push_back(rows.t[k]);
      all.X.push_back(rows.X[k]);
      all.Z.push_back(rows.Z[k]);
      all.V_x.push_back(rows.V_x[k]);
      all.X_a.push_back(rows.X_a[k]);
      all.sigma.push_back(rows.sigma[k]);
      all.W.push_back(rows.W[k]);
      all.kinetic_energy.push_back(rows.kinetic_energy[k]);
      all.Z_bottom.push_back(rows.Z_bottom.empty() ? old_bottom : rows.Z_bottom[k]);
    }
  };
  for (const auto seg : committed_segments(path_, info)) {
    try {
      Handle part = open_segment(path_, segment_name(seg), info);
      take(read_rows(part));
    } catch (const std::exception& e) {
      complete = false;
      if (may_retry && current_id() != info.id) return all;  // compacted meanwhile: read again
      std::fprintf(stderr, "%s: the series rows up to step %lld are damaged (%s); leaving them out\n", path_.c_str(),
                   static_cast<long long>(seg), e.what());
    }
  }
  try {
    take(read_rows(file));
  } catch (const h5::Error& e) {
    std::fprintf(stderr, "%s: the newest series rows are damaged (%s); leaving them out\n", path_.c_str(), e.what());
  }
  return all;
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
  if (h5::exists(series, kBottomColumn)) {  // a file from before the column gets none: it reads as fixed
    if (keep < steps.size()) h5::truncate(series, kBottomColumn, keep);
    h5::append_vector(series, kBottomColumn, copy.Z_bottom);
  }
  if (H5Aexists(series, "checksum") > 0) {  // a compacted file's: over every row it now holds
    H5Adelete(series, "checksum");
    Series now;
    now.step = h5::read_vector<std::int64_t>(series, "step");
    for_each_series_column(now, [&series](const char* name, std::vector<double>& v) { v = h5::read_vector<double>(series, name); });
    if (h5::exists(series, kBottomColumn)) now.Z_bottom = h5::read_vector<double>(series, kBottomColumn);
    h5::write_attribute<std::uint64_t>(series, "checksum", series_checksum(now));
  }
  write_snapshot(h5::create_group(snapshots, snapshot_name(snapshot.step)), snapshot);
}

}  // namespace

namespace {

// Copies every root attribute of `from` to `to`, except those named in skip.
void copy_root_attributes(hid_t from, hid_t to, const std::vector<std::string>& skip) {
  H5O_info_t oinfo;
  if (H5Oget_info2(from, &oinfo, H5O_INFO_NUM_ATTRS) < 0) throw h5::Error("HDF5: cannot list attributes");
  for (hsize_t k = 0; k < oinfo.num_attrs; ++k) {
    Handle attr(H5Aopen_by_idx(from, ".", H5_INDEX_NAME, H5_ITER_INC, k, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                "open attribute");
    const ssize_t length = H5Aget_name(attr, 0, nullptr);
    std::string name(static_cast<std::size_t>(length) + 1, '\0');
    H5Aget_name(attr, name.size(), name.data());
    name.resize(static_cast<std::size_t>(length));
    if (std::find(skip.begin(), skip.end(), name) != skip.end()) continue;
    Handle type(H5Aget_type(attr), H5Tclose, "get type of " + name);
    Handle space(H5Aget_space(attr), H5Sclose, "get dataspace of " + name);
    const hssize_t points = H5Sget_simple_extent_npoints(space);
    std::vector<char> buffer(H5Tget_size(type) * static_cast<std::size_t>(std::max<hssize_t>(points, 1)));
    if (H5Aread(attr, type, buffer.data()) < 0) throw h5::Error("HDF5: cannot read attribute " + name);
    Handle copy(H5Acreate2(to, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, "create attribute " + name);
    if (H5Awrite(copy, type, buffer.data()) < 0) throw h5::Error("HDF5: cannot write attribute " + name);
  }
}

// The body of a version-2 main file: the identity attributes, the series rows
// since the previous snapshot (checksummed) and the new snapshot.
void write_main_body(hid_t file, std::uint64_t id, const std::string& base, const Series& rows, const DynamicState& snapshot,
                     std::int64_t previous_step = -1) {
  h5::write_attribute<std::int32_t>(file, "format_version", kTrajectoryFormatVersion);
  // the snapshot before this one (in a segment): a reader can tell the folder is missing
  if (previous_step >= 0) h5::write_attribute<std::int64_t>(file, "previous_step", previous_step);
  h5::write_attribute<std::uint64_t>(file, "trajectory_id", id);
  if (!base.empty()) h5::write_string_attribute(file, "base_segment", base);
  Handle series = h5::create_group(file, "series");
  Series copy = rows;  // contiguous: a few rows, no chunk to fill
  h5::write_vector(series, "step", copy.step);
  for_each_series_column(copy, [&series](const char* name, std::vector<double>& v) { h5::write_vector(series, name, v); });
  h5::write_vector(series, kBottomColumn, copy.Z_bottom);
  h5::write_attribute<std::uint64_t>(series, "checksum", series_checksum(rows));
  write_snapshot(h5::create_group(h5::create_group(file, "snapshots"), snapshot_name(snapshot.step)), snapshot);
}

void keep_as_segment(const std::string& path, const std::string& name) { h5::keep_as_segment(path, h5::segment_dir(path), name); }

void remove_segments_after(const std::string& path, std::int64_t step) {
  bool removed = false;
  for (const auto s : segment_steps(path))
    if (s > step) removed = ::unlink(segment_path(path, segment_name(s)).c_str()) == 0 || removed;
  if (removed) h5::sync_directory_of(segment_path(path, "x"));
}

}  // namespace

void TrajectoryFile::create(const std::string& path, const TrajectoryHeader& header, const SceneGeometry& geometry,
                            const Series& rows, const DynamicState& snapshot) {
  std::error_code ignored;
  std::filesystem::remove_all(h5::segment_dir(path), ignored);  // another trajectory's segments
  h5::write_atomically(path, false, [&](hid_t file) {
    h5::write_string_attribute(file, "format", kTrajectoryFormat);
    h5::write_string_attribute(file, "code_version", code_version());
    h5::write_string_attribute(file, "config", header.config_text);
    h5::write_attribute(file, "snapshot_every", header.snapshot_every);
    h5::write_attribute(file, "series_every", header.series_every);
    write_geometry(h5::create_group(file, "scene"), geometry);
    write_main_body(file, new_trajectory_id(), "", rows, snapshot);
  });
}

void TrajectoryFile::append(const std::string& path, std::int64_t keep_until_step, const Series& rows,
                            const DynamicState& snapshot) {
  MainInfo info;
  {
    Handle old = open_file(path);
    info = main_info(old);
  }
  if (keep_until_step < info.max_step() && keep_until_step >= info.min_step()) {
    // a resume from inside a file of several snapshots (version 1): rewritten whole, once
    h5::write_atomically(path, true, [&](hid_t file) { append_rows_and_snapshot(file, keep_until_step, rows, snapshot); });
    return;
  }
  std::string base = info.base;
  if (keep_until_step >= info.max_step()) {
    // the usual append: the current main file becomes the segment of its newest snapshot
    const std::string name = segment_name(info.max_step());
    keep_as_segment(path, name);
    if (info.steps.size() > 1) base = name;
  } else {
    // a resume from an older segment: what came after it is dropped
    if (!base.empty()) {
      Handle b = open_file(segment_path(path, base));
      const auto base_steps = steps_in(b);
      if (!base_steps.empty() && base_steps.back() > keep_until_step) {
        // the resume point is inside the version-1 base file: rewrite from it, once
        h5::write_atomically_from(segment_path(path, base), path, [&](hid_t file) {
          append_rows_and_snapshot(file, keep_until_step, rows, snapshot);
        });
        remove_segments_after(path, -1);
        return;
      }
    }
    remove_segments_after(path, keep_until_step);
  }
  const std::uint64_t id = info.id != 0 ? info.id : new_trajectory_id();
  {
    Handle old = open_file(path);
    h5::write_atomically(path, false, [&](hid_t file) {
      copy_root_attributes(old, file, {"format_version", "trajectory_id", "base_segment"});
      if (H5Ocopy(old, "scene", file, "scene", H5P_DEFAULT, H5P_DEFAULT) < 0) throw h5::Error("HDF5: cannot copy the scene");
      write_main_body(file, id, base, rows, snapshot, keep_until_step);
    });
  }
  // Gathered when the segments outnumber what the main file gathered before
  // (and are at least kCompactAfter): each snapshot is copied about twice in
  // all, so an append's cost does not grow with the trajectory.
  const std::size_t segments = segment_steps(path).size();
  if (segments >= kCompactAfter && static_cast<std::int64_t>(segments) >= info.gathered) compact(path);
}

void TrajectoryFile::compact(const std::string& path) {
  std::error_code ignored;
  if (!std::filesystem::exists(h5::segment_dir(path), ignored)) return;  // one file already
  if (compaction_starts_for_testing) compaction_starts_for_testing();
  const TrajectoryFile whole(path);
  const Series rows = whole.series();
  const std::vector<std::int64_t> steps = whole.snapshot_steps();
  Handle old = open_file(path);
  const MainInfo info = main_info(old);
  // A fresh id: the segments left behind by a kill before their folder is
  // removed are then foreign to the file, and never read twice.
  h5::write_atomically(path, false, [&](hid_t file) {
    copy_root_attributes(old, file, {"format_version", "trajectory_id", "base_segment", "previous_step"});
    if (H5Ocopy(old, "scene", file, "scene", H5P_DEFAULT, H5P_DEFAULT) < 0) throw h5::Error("HDF5: cannot copy the scene");
    h5::write_attribute<std::int32_t>(file, "format_version", kTrajectoryFormatVersion);
    h5::write_attribute<std::uint64_t>(file, "trajectory_id", new_trajectory_id());
    // carried by every later main file (their root attributes are copied), so
    // an append knows it without opening what was gathered
    if (H5Aexists(file, "gathered") > 0) H5Adelete(file, "gathered");
    h5::write_attribute<std::int64_t>(file, "gathered", static_cast<std::int64_t>(steps.size()));
    Handle series = h5::create_group(file, "series");
    Series copy = rows;
    h5::create_extendible<std::int64_t>(series, "step", kSeriesChunk);
    h5::append_vector(series, "step", copy.step);
    for_each_series_column(copy, [&series](const char* name, std::vector<double>& v) {
      h5::create_extendible<double>(series, name, kSeriesChunk);
      h5::append_vector(series, name, v);
    });
    h5::create_extendible<double>(series, kBottomColumn, kSeriesChunk);
    h5::append_vector(series, kBottomColumn, copy.Z_bottom);
    h5::write_attribute<std::uint64_t>(series, "checksum", series_checksum(rows));
    // each snapshot copied as it is stored (its checksum with it): no
    // decoding; the file holding it located from one listing of the segments,
    // and opened once for the run of snapshots it holds
    Handle group = h5::create_group(file, "snapshots");
    const std::vector<std::int64_t> segments = committed_segments(path, info);
    std::optional<std::string> open_name;
    Handle source;
    for (const auto step : steps) {
      const std::string name = snapshot_name(step);
      try {
        const std::string where = location(info, segments, step);
        if (where != open_name) {
          open_name.reset();
          source = where.empty() ? open_file(path) : open_segment(path, where, info);
          open_name = where;
        }
        h5::QuietErrors quiet;
        if (H5Ocopy(source, ("snapshots/" + name).c_str(), group, name.c_str(), H5P_DEFAULT, H5P_DEFAULT) < 0)
          throw h5::Error("cannot copy it");
      } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: snapshot at step %lld is damaged (%s); not kept\n", path.c_str(), static_cast<long long>(step),
                     e.what());
      }
    }
  });
  h5::remove_segments(path);
}

}  // namespace slipfork
