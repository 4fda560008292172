#include "engine/trajectory_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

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

std::string system_error(const std::string& what, const std::string& path) {
  return path + ": cannot " + what + ": " + std::strerror(errno);
}

void fsync_path(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) throw std::runtime_error(system_error("open for sync", path));
  ::fsync(fd);
  ::close(fd);
}

void copy_file(const std::string& from, const std::string& to) {
  const int in = ::open(from.c_str(), O_RDONLY);
  if (in < 0) throw std::runtime_error(system_error("read", from));
  const int out = ::open(to.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (out < 0) {
    ::close(in);
    throw std::runtime_error(system_error("create", to));
  }
  struct stat st {};
  ::fstat(in, &st);
  off_t left = st.st_size;
  // copy_file_range keeps the copy in the kernel (and shares extents where
  // the file system can); fall back to read/write elsewhere.
  while (left > 0) {
    const ssize_t n = ::copy_file_range(in, nullptr, out, nullptr, static_cast<std::size_t>(left), 0);
    if (n <= 0) break;
    left -= n;
  }
  if (left > 0) {
    ::lseek(in, st.st_size - left, SEEK_SET);
    ::lseek(out, st.st_size - left, SEEK_SET);
    std::vector<char> buf(1 << 20);
    ssize_t n;
    while ((n = ::read(in, buf.data(), buf.size())) > 0)
      if (::write(out, buf.data(), static_cast<std::size_t>(n)) != n) break;
  }
  ::close(in);
  ::close(out);
}

// Applies `modify` to a copy of the file (or to a new file) and renames the
// copy over it: readers see either the old or the new complete version.
void update_atomically(const std::string& path, bool from_existing, const std::function<void(hid_t)>& modify) {
  const std::string tmp = path + ".tmp";
  {
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "create file access list");
    // the 1.8 format and later: object headers carry checksums
    H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST);
    Handle file;
    if (from_existing) {
      copy_file(path, tmp);
      file = Handle(H5Fopen(tmp.c_str(), H5F_ACC_RDWR, fapl), H5Fclose, "open " + tmp);
    } else {
      file = Handle(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl), H5Fclose, "create " + tmp);
    }
    modify(file);
  }
  fsync_path(tmp, O_RDONLY);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error(system_error("rename onto", path));
  const auto slash = path.rfind('/');
  fsync_path(slash == std::string::npos ? "." : path.substr(0, slash + 1), O_RDONLY | O_DIRECTORY);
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
  update_atomically(path, false, [&](hid_t file) {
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
  update_atomically(path, true, [&](hid_t file) { append_rows_and_snapshot(file, keep_until_step, rows, snapshot); });
}

}  // namespace slipfork
