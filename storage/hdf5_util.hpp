// Thin RAII and typed helpers over the HDF5 C API, used by the file formats.
#pragma once
#include <hdf5.h>

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace slipfork::h5 {

// Raised by every helper on an HDF5 failure; callers add the file name.
struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer, const std::string& what) : id_(id), closer_(closer) {
    if (id_ < 0) throw Error("HDF5: cannot " + what);
  }
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept {
    std::swap(id_, o.id_);
    std::swap(closer_, o.closer_);
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() {
    if (id_ >= 0) closer_(id_);
  }
  hid_t get() const { return id_; }
  // Gives the id up without closing it (to close it with a checked call).
  hid_t release() {
    const hid_t id = id_;
    id_ = -1;
    return id;
  }
  operator hid_t() const { return id_; }

 private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

// Silences HDF5's own error printing while alive: we report our own messages.
class QuietErrors {
 public:
  QuietErrors() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietErrors() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

template <class T>
hid_t native_type() {
  if constexpr (std::is_same_v<T, double>) return H5T_NATIVE_DOUBLE;
  else if constexpr (std::is_same_v<T, std::int32_t>) return H5T_NATIVE_INT32;
  else if constexpr (std::is_same_v<T, std::int64_t>) return H5T_NATIVE_INT64;
  else if constexpr (std::is_same_v<T, std::uint64_t>) return H5T_NATIVE_UINT64;
  else static_assert(sizeof(T) == 0, "unsupported type");
}

// Applies `modify` to a copy of the file (or to a new file when
// from_existing is false) and renames the copy over it, after an fsync:
// readers, and a kill at any moment, see either the old or the new
// complete version. HDF5 builds the copy in memory; it is written to
// PATH.tmp, fsynced, closed and renamed over PATH, and the directory fsynced,
// each call through storage/write_layer.hpp (where tests make them fail).
// Every one is checked: on a failure the copy is removed and IoError names
// the file and the cause (base/errors.hpp); the file keeps its last complete
// version.
void write_atomically(const std::string& path, bool from_existing, const std::function<void(hid_t)>& modify);
// The same, starting from a copy of `source` (another file) instead of `path`.
void write_atomically_from(const std::string& source, const std::string& path, const std::function<void(hid_t)>& modify);
// fsyncs the directory holding `path` (a rename or link in it is then
// durable); IoError naming it otherwise.
void sync_directory_of(const std::string& path);
// Makes dir/name a hard link to the file `path` (a copy where the file system
// has no hard links, written to dir/name.tmp, fsynced and renamed), durably:
// the directory is created and synced as needed. IoError naming `path` (the
// copy's name for a failed copy) and the cause otherwise.
void keep_as_segment(const std::string& path, const std::string& dir, const std::string& name);
// The cause of a failed write as write_atomically reports it.
std::string failure_cause(int saved_errno, const std::string& path);

// The folder of a file's segments: PATH.seg (trajectory and results files).
std::string segment_dir(const std::string& path);
// Removes PATH.seg/ once PATH holds everything (after a compaction), and
// syncs the directory; a failure is only reported: the folder's files are
// then foreign to PATH and ignored by its readers.
void remove_segments(const std::string& path);
// The numbers N of the files PREFIX + N (12 digits) + ".h5" in `dir`,
// ascending; none when the folder does not exist.
std::vector<std::int64_t> numbered_files(const std::string& dir, const std::string& prefix);

Handle open_group(hid_t parent, const std::string& name);
// An existing HDF5 file, read-only; InputError naming it when it is missing,
// not HDF5 (`expected` says what it should be) or damaged.
Handle open_read_only(const std::string& path, const std::string& expected);
Handle create_group(hid_t parent, const std::string& name);
bool exists(hid_t parent, const std::string& name);
std::vector<std::string> children(hid_t group);

// Contiguous 1-D dataset written in one go.
template <class T>
void write_vector(hid_t parent, const std::string& name, const std::vector<T>& v);
template <class T>
std::vector<T> read_vector(hid_t parent, const std::string& name);

// Chunked, extendible 1-D dataset (time series).
template <class T>
void create_extendible(hid_t parent, const std::string& name, hsize_t chunk = 4096);
template <class T>
void append_vector(hid_t parent, const std::string& name, const std::vector<T>& v);
void truncate(hid_t parent, const std::string& name, std::size_t length);

template <class T>
void write_attribute(hid_t object, const std::string& name, const T& value);
void write_string_attribute(hid_t object, const std::string& name, const std::string& value);
template <class T>
T read_attribute(hid_t object, const std::string& name);
std::string read_string_attribute(hid_t object, const std::string& name);

}  // namespace slipfork::h5
