// An exclusive lock on PATH.lock, held while alive: two writers of the same
// file (a resumed job and the orphaned ranks of a killed one) would
// overwrite each other's versions. The kernel drops the lock when the
// process dies, however it dies.
#pragma once
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <string>

#include "engine/config.hpp"

namespace slipfork {

class FileLock {
 public:
  explicit FileLock(const std::string& path)
      : name_(path + ".lock"), fd_(::open(name_.c_str(), O_RDWR | O_CREAT, 0644)) {
    if (fd_ < 0) throw InputError(path + ".lock: cannot create the lock file");
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);  // the holder's file: not ours to remove
      throw InputError(path + " is being written by another slipfork process (it holds " + path + ".lock)");
    }
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  // Removed while still held, so a failed or finished run leaves nothing behind.
  ~FileLock() {
    ::unlink(name_.c_str());
    ::close(fd_);
  }

 private:
  std::string name_;
  int fd_;
};

}  // namespace slipfork
