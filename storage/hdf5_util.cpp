#include "storage/hdf5_util.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <cstring>
#include <new>
#include <stdexcept>

#include "engine/config.hpp"
#include "storage/write_layer.hpp"

namespace slipfork::h5 {
namespace {

// Thrown by the steps of a write: what failed, with errno's cause.
struct WriteFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string system_error(const std::string& what, const std::string& path) {
  return path + ": cannot " + what + ": " + std::strerror(errno);
}

// ---- The file driver HDF5 writes the new file with: in memory.
//
// HDF5 builds the whole new file in memory (its metadata cache, its raw data,
// at every call of `modify`, at the flush and at the close); then the image
// is written to the temporary file with the calls of storage/write_layer.hpp,
// where a test makes any of them fail with a chosen errno. So no write fails
// inside HDF5, whose error paths are not to be trusted (HDF5 1.10.8 crashes
// when a write fails inside H5Ocopy), and the cause of a failure is the errno
// of our own call. The file has the layout the POSIX driver gives it: the
// same library code places the same bytes at the same addresses, with no
// driver information in the superblock, so any HDF5 program reads it with
// the default driver. The new file is held in memory while it is written: a
// main file is small (its snapshot and the rows since the one before); a
// version-1 file rewritten on a resume from inside it, once, is held whole.

// The new file's bytes, filled by the driver while HDF5 writes it: size is
// its end of address space once it is closed.
struct FileImage {
  std::vector<unsigned char> bytes;
  haddr_t size = 0;
  bool closed = false;
};

// The image the driver fills on this thread (write_atomically_from sets it).
thread_local FileImage* t_image = nullptr;
// The errno of the driver's first failure on this thread since
// write_atomically_from last reset it; 0 when none failed. A write whose
// driver failed fails whole, whatever HDF5 made of the error.
thread_local int t_driver_errno = 0;
// True while H5Fcreate makes the new file on this thread.
thread_local bool t_creating = false;

herr_t driver_failed(int error) {
  if (t_driver_errno == 0) t_driver_errno = error != 0 ? error : EIO;
  return -1;
}

struct DriverFile {
  H5FD_t pub;  // first: HDF5 fills it in
  FileImage* image = nullptr;
  haddr_t eoa = 0;
};

constexpr haddr_t kDriverMaxAddr = (static_cast<haddr_t>(1) << (8 * sizeof(off_t) - 1)) - 1;

DriverFile* as_driver_file(H5FD_t* f) { return reinterpret_cast<DriverFile*>(f); }
const DriverFile* as_driver_file(const H5FD_t* f) { return reinterpret_cast<const DriverFile*>(f); }

// An existing file's bytes, read through the write layer: the file a write
// starts from (write_atomically_from), never written to.
bool load_image(const char* name, std::vector<unsigned char>& bytes) {
  const int fd = io::open(name, O_RDONLY);
  if (fd < 0) return false;
  struct stat st {};
  bool ok = ::fstat(fd, &st) == 0;
  if (ok) {
    try {
      bytes.resize(static_cast<std::size_t>(st.st_size));
    } catch (const std::bad_alloc&) {
      errno = ENOMEM;
      ok = false;
    }
  }
  std::size_t done = 0;
  while (ok && done < bytes.size()) {
    const ssize_t n = io::pread(fd, bytes.data() + done, bytes.size() - done, static_cast<off_t>(done));
    if (n <= 0) {
      if (n == 0) errno = EIO;  // shorter than it was a moment ago
      ok = false;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  const int cause = errno;
  ::close(fd);  // read only: its close changes nothing
  errno = cause;
  return ok;
}

H5FD_t* driver_open(const char* name, unsigned flags, hid_t, haddr_t maxaddr) {
  if (!name || !*name || maxaddr == 0 || maxaddr == HADDR_UNDEF) return nullptr;
  FileImage* image = t_image;
  if (!image || image->closed || !(flags & H5F_ACC_RDWR)) return nullptr;  // only the new file of a write
  // H5Fcreate first opens the file without creating it, to find it among the files it has open;
  // the new file is no such file: answered at once, HDF5 goes on to create it
  if (t_creating && !(flags & H5F_ACC_CREAT)) return nullptr;
  if (!(flags & H5F_ACC_CREAT) && !load_image(name, image->bytes)) {
    driver_failed(errno);
    return nullptr;
  }
  if (flags & H5F_ACC_TRUNC) image->bytes.clear();
  auto* file = new (std::nothrow) DriverFile{};
  if (!file) {
    driver_failed(ENOMEM);
    return nullptr;
  }
  file->image = image;
  t_image = nullptr;  // one file per image
  return &file->pub;
}

herr_t driver_close(H5FD_t* f) {
  DriverFile* file = as_driver_file(f);
  file->image->size = file->eoa;
  file->image->closed = true;
  delete file;
  return 0;
}

int driver_cmp(const H5FD_t* a, const H5FD_t* b) {
  const DriverFile *x = as_driver_file(a), *y = as_driver_file(b);
  return x->image == y->image ? 0 : (x->image < y->image ? -1 : 1);
}

herr_t driver_query(const H5FD_t*, unsigned long* flags) {
  if (flags) {
    *flags = H5FD_FEAT_AGGREGATE_METADATA | H5FD_FEAT_ACCUMULATE_METADATA | H5FD_FEAT_DATA_SIEVE |
             H5FD_FEAT_AGGREGATE_SMALLDATA;
#ifdef H5FD_FEAT_DEFAULT_VFD_COMPATIBLE
    *flags |= H5FD_FEAT_DEFAULT_VFD_COMPATIBLE;  // a file the default driver opens
#endif
  }
  return 0;
}

haddr_t driver_get_eoa(const H5FD_t* f, H5FD_mem_t) { return as_driver_file(f)->eoa; }
herr_t driver_set_eoa(H5FD_t* f, H5FD_mem_t, haddr_t addr) {
  if (addr > kDriverMaxAddr) return -1;
  as_driver_file(f)->eoa = addr;
  return 0;
}
haddr_t driver_get_eof(const H5FD_t* f, H5FD_mem_t) { return as_driver_file(f)->image->bytes.size(); }

herr_t driver_get_handle(H5FD_t* f, hid_t, void** handle) {
  if (!handle) return -1;
  *handle = &as_driver_file(f)->image->bytes;
  return 0;
}

herr_t driver_read(H5FD_t* f, H5FD_mem_t, hid_t, haddr_t addr, size_t size, void* buffer) {
  const auto& bytes = as_driver_file(f)->image->bytes;
  if (addr == HADDR_UNDEF || addr > kDriverMaxAddr || size > kDriverMaxAddr - addr) return -1;
  // past the end of what was written, within the address space: zeros
  const std::size_t have = addr < bytes.size() ? std::min<std::size_t>(size, bytes.size() - addr) : 0;
  if (have > 0) std::memcpy(buffer, bytes.data() + addr, have);
  std::memset(static_cast<char*>(buffer) + have, 0, size - have);
  return 0;
}

herr_t driver_write(H5FD_t* f, H5FD_mem_t, hid_t, haddr_t addr, size_t size, const void* buffer) {
  auto& bytes = as_driver_file(f)->image->bytes;
  if (addr == HADDR_UNDEF || addr > kDriverMaxAddr || size > kDriverMaxAddr - addr) return -1;
  try {
    if (addr + size > bytes.size()) bytes.resize(addr + size);
  } catch (const std::bad_alloc&) {
    return driver_failed(ENOMEM);
  }
  std::memcpy(bytes.data() + addr, buffer, size);
  return 0;
}

herr_t driver_truncate(H5FD_t* f, hid_t, hbool_t) {
  DriverFile* file = as_driver_file(f);
  try {
    file->image->bytes.resize(file->eoa);  // as the POSIX driver sets the file's size
  } catch (const std::bad_alloc&) {
    return driver_failed(ENOMEM);
  }
  return 0;
}

// The driver's id, registered once.
hid_t image_driver() {
  static const hid_t id = [] {
    H5FD_class_t c{};
#ifdef H5FD_CLASS_VERSION  // HDF5 1.14: the class's version and a value above the library's
    c.version = H5FD_CLASS_VERSION;
    c.value = static_cast<H5FD_class_value_t>(0x5f17);
#endif
    c.name = "slipfork_image";
    c.maxaddr = kDriverMaxAddr;
    c.fc_degree = H5F_CLOSE_WEAK;
    c.open = driver_open;
    c.close = driver_close;
    c.cmp = driver_cmp;
    c.query = driver_query;
    c.get_eoa = driver_get_eoa;
    c.set_eoa = driver_set_eoa;
    c.get_eof = driver_get_eof;
    c.get_handle = driver_get_handle;
    c.read = driver_read;
    c.write = driver_write;
    c.truncate = driver_truncate;
    const H5FD_mem_t map[H5FD_MEM_NTYPES] = H5FD_FLMAP_DICHOTOMY;
    std::copy(map, map + H5FD_MEM_NTYPES, c.fl_map);
    return H5FDregister(&c);
  }();
  if (id < 0) throw WriteFailure("HDF5: cannot register the file driver");
  return id;
}

// ---- The steps of a write, each through the write layer.

void fsync_path(const std::string& path, bool directory) {
  const int fd = io::open(path, directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) throw WriteFailure(system_error("open for sync", path));
  const bool synced = (directory ? io::fsync_dir(fd) : io::fsync(fd)) == 0;
  const int cause = errno;
  ::close(fd);  // opened only to sync: its close changes nothing
  errno = cause;
  if (!synced) throw WriteFailure(system_error("sync", path));
}

// Writes `size` bytes to a new file `path` and fsyncs it.
void write_file(const std::string& path, const unsigned char* data, std::size_t size) {
  const int fd = io::open(path, O_WRONLY | O_CREAT | O_TRUNC, 0666);
  if (fd < 0) throw WriteFailure(system_error("create", path));
  if (io::pwrite_all(fd, data, size, 0) < 0 || io::fsync(fd) != 0) {
    const int cause = errno;
    io::close(fd);
    errno = cause;
    throw WriteFailure(system_error("write", path));
  }
  if (io::close(fd) != 0) throw WriteFailure(system_error("write", path));
}

// Copies the file `from` to a new file `to` and fsyncs the copy.
void copy_file(const std::string& from, const std::string& to) {
  const int in = io::open(from, O_RDONLY);
  if (in < 0) throw WriteFailure(system_error("read", from));
  const int out = io::open(to, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (out < 0) {
    const int cause = errno;
    ::close(in);
    errno = cause;
    throw WriteFailure(system_error("create", to));
  }
  struct stat st {};
  ::fstat(in, &st);
  off_t left = st.st_size;
  // copy_file_range keeps the copy in the kernel (and shares extents where
  // the file system can); fall back to read/write elsewhere.
  while (left > 0) {
    const ssize_t n = io::copy(in, out, static_cast<std::size_t>(left));
    if (n < 0 && errno != EXDEV && errno != EINVAL && errno != ENOSYS && errno != EOPNOTSUPP) left = -left;  // a real failure
    if (n <= 0) break;
    left -= n;
  }
  bool failed = left < 0;
  if (left > 0) {
    ::lseek(in, st.st_size - left, SEEK_SET);
    ::lseek(out, st.st_size - left, SEEK_SET);
    std::vector<char> buf(1 << 20);
    ssize_t n;
    while ((n = io::read(in, buf.data(), buf.size())) > 0)
      if (io::write(out, buf.data(), static_cast<std::size_t>(n)) != n) {
        failed = true;
        break;
      }
    failed = failed || n < 0;
  }
  failed = failed || io::fsync(out) != 0;
  const int cause = errno;
  ::close(in);  // read only: its close changes nothing
  errno = 0;
  failed = io::close(out) != 0 || failed;
  if (failed) {
    if (errno == 0) errno = cause;
    throw WriteFailure(system_error("write", to));
  }
}

// The cause of a failed write: errno when the failing call set one, else the
// state of the file system holding `path` (a full disk shows in statvfs).
std::string cause_of_failure(int saved_errno, const std::string& path) {
  if (saved_errno != 0) return std::strerror(saved_errno);
  struct statvfs fs {};
  const auto slash = path.rfind('/');
  if (::statvfs(slash == std::string::npos ? "." : path.substr(0, slash + 1).c_str(), &fs) == 0 && fs.f_bavail == 0)
    return std::strerror(ENOSPC);
  return "the write failed";
}

}  // namespace

void write_atomically(const std::string& path, bool from_existing, const std::function<void(hid_t)>& modify) {
  write_atomically_from(from_existing ? path : std::string(), path, modify);
}

void sync_directory_of(const std::string& path) {
  const auto slash = path.rfind('/');
  try {
    fsync_path(slash == std::string::npos ? "." : path.substr(0, slash + 1), true);
  } catch (const WriteFailure& e) {
    throw IoError(std::string(e.what()) + " (the new version of " + path + " may not survive a power loss)");
  }
}

std::string failure_cause(int saved_errno, const std::string& path) { return cause_of_failure(saved_errno, path); }

void write_atomically_from(const std::string& source, const std::string& path, const std::function<void(hid_t)>& modify) {
  const bool from_existing = !source.empty();
  const std::string tmp = path + ".tmp";
  QuietErrors quiet;  // our own message names the file and the cause; HDF5's stack says no more
  FileImage image;
  struct Reset {
    ~Reset() {
      t_image = nullptr;
      t_creating = false;
    }
  } reset;
  try {
    errno = 0;
    t_driver_errno = 0;
    {
      Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "create file access list");
      // the 1.8 format and later: object headers carry checksums
      H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST);
      // HDF5 writes the file in memory (above); we write it out
      if (H5Pset_driver(fapl, image_driver(), nullptr) < 0) throw WriteFailure("HDF5: cannot set the file driver");
      t_image = &image;
      Handle file;
      if (from_existing) {
        // the driver reads `source` whole: it is never written to
        file = Handle(H5Fopen(source.c_str(), H5F_ACC_RDWR, fapl), H5Fclose, "open " + source);
      } else {
        t_creating = true;
        const hid_t id = H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
        t_creating = false;
        file = Handle(id, H5Fclose, "create " + tmp);
      }
      modify(file);
      if (H5Fflush(file, H5F_SCOPE_GLOBAL) < 0) throw WriteFailure("HDF5: cannot flush " + tmp);
      if (H5Fclose(file.release()) < 0) throw WriteFailure("HDF5: cannot close " + tmp);
      // a failure inside the driver fails the whole write, whatever HDF5 made of it
      if (t_driver_errno != 0 || !image.closed) throw WriteFailure("HDF5: cannot write " + tmp);
    }
    if (image.bytes.size() < image.size) image.bytes.resize(image.size);
    write_file(tmp, image.bytes.data(), image.size);
    if (io::rename(tmp, path) != 0) throw WriteFailure(system_error("rename onto", path));
  } catch (const InputError&) {
    ::unlink(tmp.c_str());
    throw;
  } catch (const std::exception& e) {
    // the driver's errno where HDF5 failed (the library may change errno after)
    const std::string cause = cause_of_failure(t_driver_errno != 0 ? t_driver_errno : errno, tmp);
    ::unlink(tmp.c_str());
    throw IoError(path + ": cannot be written (" + cause + "); it keeps its last complete version");
  }
  // the rename is durable once the directory is synced
  sync_directory_of(path);
}

namespace {

// A copy of `from` made durable under the name `to` (temporary name, fsync,
// rename, directory fsync); IoError naming `to` otherwise.
void copy_atomically(const std::string& from, const std::string& to) {
  const std::string tmp = to + ".tmp";
  try {
    errno = 0;
    copy_file(from, tmp);
    if (io::rename(tmp, to) != 0) throw WriteFailure(system_error("rename onto", to));
  } catch (const std::exception&) {
    const std::string cause = cause_of_failure(errno, tmp);
    ::unlink(tmp.c_str());
    throw IoError(to + ": cannot be written (" + cause + "); it keeps its last complete version");
  }
  sync_directory_of(to);
}

}  // namespace

void keep_as_segment(const std::string& path, const std::string& dir, const std::string& name) {
  const std::string target = dir + "/" + name, tmp = target + ".tmp";
  auto fail = [&path](int cause) {
    throw IoError(path + ": cannot be written (" + cause_of_failure(cause, path) + "); it keeps its last complete version");
  };
  errno = 0;
  if (io::mkdir(dir, 0755) == 0) {
    sync_directory_of(dir);
  } else if (errno != EEXIST) {
    fail(errno);
  }
  // Already kept (a write that failed after keeping it, now retried): linking again would leave
  // the temporary name behind, since rename onto another link of the same file does nothing.
  struct stat kept {}, current {};
  if (::stat(target.c_str(), &kept) == 0 && ::stat(path.c_str(), &current) == 0 && kept.st_dev == current.st_dev &&
      kept.st_ino == current.st_ino)
    return;
  ::unlink(tmp.c_str());
  if (io::link(path, tmp) != 0) {
    const int cause = errno;
    if (cause != EPERM && cause != EXDEV && cause != ENOTSUP && cause != EMLINK && cause != ENOSYS) fail(cause);
    copy_atomically(path, target);
    return;
  }
  if (io::rename(tmp, target) != 0) {
    const int cause = errno;
    ::unlink(tmp.c_str());
    fail(cause);
  }
  ::unlink(tmp.c_str());  // gone after a real rename; left by one onto a link of the same file
  sync_directory_of(target);
}

std::string segment_dir(const std::string& path) { return path + ".seg"; }

void remove_segments(const std::string& path) {
  std::error_code error;
  std::filesystem::remove_all(segment_dir(path), error);
  if (error) std::fprintf(stderr, "%s: warning: cannot remove %s (%s); its files are no longer read\n", path.c_str(),
                          segment_dir(path).c_str(), error.message().c_str());
  else sync_directory_of(path);
}

std::vector<std::int64_t> numbered_files(const std::string& dir, const std::string& prefix) {
  std::vector<std::int64_t> out;
  DIR* folder = ::opendir(dir.c_str());
  if (!folder) return out;
  const std::size_t length = prefix.size() + 12 + 3;
  while (const dirent* e = ::readdir(folder)) {
    const std::string name = e->d_name;
    if (name.size() != length || name.rfind(prefix, 0) != 0 || name.substr(length - 3) != ".h5") continue;
    const std::string digits = name.substr(prefix.size(), 12);
    if (digits.find_first_not_of("0123456789") != std::string::npos) continue;
    out.push_back(std::stoll(digits));
  }
  ::closedir(folder);
  std::sort(out.begin(), out.end());
  return out;
}

Handle open_group(hid_t parent, const std::string& name) {
  return Handle(H5Gopen2(parent, name.c_str(), H5P_DEFAULT), H5Gclose, "open group " + name);
}

Handle open_read_only(const std::string& path, const std::string& expected) {
  QuietErrors quiet;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(path + ": no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path + ": not an HDF5 file (expected " + expected + ")");
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) throw InputError(path + ": cannot be read as HDF5 (truncated or damaged)");
  return Handle(id, H5Fclose, "open " + path);
}

Handle create_group(hid_t parent, const std::string& name) {
  return Handle(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                "create group " + name);
}

bool exists(hid_t parent, const std::string& name) { return H5Lexists(parent, name.c_str(), H5P_DEFAULT) > 0; }

std::vector<std::string> children(hid_t group) {
  // One iteration over the links: asking for the k-th name by index instead
  // sorts the group's whole link table on every call.
  std::vector<std::string> names;
  const auto collect = [](hid_t, const char* name, const H5L_info_t*, void* out) -> herr_t {
    static_cast<std::vector<std::string>*>(out)->emplace_back(name);
    return 0;
  };
  hsize_t position = 0;
  if (H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, &position, collect, &names) < 0)
    throw Error("HDF5: cannot list group");
  return names;
}

template <class T>
void write_vector(hid_t parent, const std::string& name, const std::vector<T>& v) {
  const hsize_t dims[1] = {v.size()};
  Handle space(H5Screate_simple(1, dims, nullptr), H5Sclose, "create dataspace");
  Handle set(H5Dcreate2(parent, name.c_str(), native_type<T>(), space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
             H5Dclose, "create dataset " + name);
  if (!v.empty() && H5Dwrite(set, native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw Error("HDF5: cannot write dataset " + name);
}

template <class T>
std::vector<T> read_vector(hid_t parent, const std::string& name) {
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "open dataset " + name);
  Handle space(H5Dget_space(set), H5Sclose, "get dataspace of " + name);
  if (H5Sget_simple_extent_ndims(space) != 1) throw Error("HDF5: dataset " + name + " is not 1-D");
  hsize_t dims[1];
  H5Sget_simple_extent_dims(space, dims, nullptr);
  std::vector<T> v(dims[0]);
  if (!v.empty() && H5Dread(set, native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
    throw Error("HDF5: cannot read dataset " + name);
  return v;
}

template <class T>
void create_extendible(hid_t parent, const std::string& name, hsize_t chunk_size) {
  const hsize_t dims[1] = {0}, maxdims[1] = {H5S_UNLIMITED}, chunk[1] = {chunk_size};
  Handle space(H5Screate_simple(1, dims, maxdims), H5Sclose, "create dataspace");
  Handle props(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "create property list");
  H5Pset_chunk(props, 1, chunk);
  Handle set(H5Dcreate2(parent, name.c_str(), native_type<T>(), space, H5P_DEFAULT, props, H5P_DEFAULT),
             H5Dclose, "create dataset " + name);
}

template <class T>
void append_vector(hid_t parent, const std::string& name, const std::vector<T>& v) {
  if (v.empty()) return;
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "open dataset " + name);
  hsize_t old_size[1];
  {
    Handle space(H5Dget_space(set), H5Sclose, "get dataspace of " + name);
    H5Sget_simple_extent_dims(space, old_size, nullptr);
  }
  const hsize_t new_size[1] = {old_size[0] + v.size()}, count[1] = {v.size()};
  if (H5Dset_extent(set, new_size) < 0) throw Error("HDF5: cannot extend dataset " + name);
  Handle file_space(H5Dget_space(set), H5Sclose, "get dataspace of " + name);
  H5Sselect_hyperslab(file_space, H5S_SELECT_SET, old_size, nullptr, count, nullptr);
  Handle mem_space(H5Screate_simple(1, count, nullptr), H5Sclose, "create dataspace");
  if (H5Dwrite(set, native_type<T>(), mem_space, file_space, H5P_DEFAULT, v.data()) < 0)
    throw Error("HDF5: cannot append to dataset " + name);
}

void truncate(hid_t parent, const std::string& name, std::size_t length) {
  Handle set(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, "open dataset " + name);
  const hsize_t size[1] = {length};
  if (H5Dset_extent(set, size) < 0) throw Error("HDF5: cannot truncate dataset " + name);
}

template <class T>
void write_attribute(hid_t object, const std::string& name, const T& value) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "create dataspace");
  if (H5Aexists(object, name.c_str()) > 0) H5Adelete(object, name.c_str());
  Handle attr(H5Acreate2(object, name.c_str(), native_type<T>(), space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              "create attribute " + name);
  if (H5Awrite(attr, native_type<T>(), &value) < 0) throw Error("HDF5: cannot write attribute " + name);
}

void write_string_attribute(hid_t object, const std::string& name, const std::string& value) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, "copy string type");
  H5Tset_size(type, value.size() + 1);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "create dataspace");
  if (H5Aexists(object, name.c_str()) > 0) H5Adelete(object, name.c_str());
  Handle attr(H5Acreate2(object, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              "create attribute " + name);
  if (H5Awrite(attr, type, value.c_str()) < 0) throw Error("HDF5: cannot write attribute " + name);
}

template <class T>
T read_attribute(hid_t object, const std::string& name) {
  Handle attr(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, "open attribute " + name);
  T value{};
  if (H5Aread(attr, native_type<T>(), &value) < 0) throw Error("HDF5: cannot read attribute " + name);
  return value;
}

std::string read_string_attribute(hid_t object, const std::string& name) {
  Handle attr(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, "open attribute " + name);
  Handle type(H5Aget_type(attr), H5Tclose, "get type of " + name);
  if (H5Tget_class(type) != H5T_STRING) throw Error("HDF5: attribute " + name + " is not a string");
  std::string value(H5Tget_size(type), '\0');
  Handle mem_type(H5Tcopy(H5T_C_S1), H5Tclose, "copy string type");
  H5Tset_size(mem_type, value.size());
  if (H5Aread(attr, mem_type, value.data()) < 0) throw Error("HDF5: cannot read attribute " + name);
  value.resize(value.find('\0') == std::string::npos ? value.size() : value.find('\0'));
  return value;
}

#define SLIPFORK_H5_INSTANTIATE(T)                                                        \
  template void write_vector<T>(hid_t, const std::string&, const std::vector<T>&);       \
  template std::vector<T> read_vector<T>(hid_t, const std::string&);                     \
  template void create_extendible<T>(hid_t, const std::string&, hsize_t);                \
  template void append_vector<T>(hid_t, const std::string&, const std::vector<T>&);      \
  template void write_attribute<T>(hid_t, const std::string&, const T&);                 \
  template T read_attribute<T>(hid_t, const std::string&);
SLIPFORK_H5_INSTANTIATE(double)
SLIPFORK_H5_INSTANTIATE(std::int32_t)
SLIPFORK_H5_INSTANTIATE(std::int64_t)
SLIPFORK_H5_INSTANTIATE(std::uint64_t)
#undef SLIPFORK_H5_INSTANTIATE

}  // namespace slipfork::h5
