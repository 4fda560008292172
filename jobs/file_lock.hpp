// An exclusive lock on PATH.lock, held while alive: two writers of the same
// file (a resumed job and the orphaned ranks of a killed one) would
// overwrite each other's versions. The kernel drops the lock when the
// process dies, however it dies.
//
// flock(2) on an opened PATH.lock, then a check that the inode locked is
// still the one the path names: a holder removes PATH.lock before it lets go,
// so a process that opened the file before that removal may lock the removed
// inode; it sees that the path now names another inode (or none), closes and
// tries again. Only a holder removes the file, and only while it still holds
// it, so at most one process ever holds the inode the path names
// (jobs/file_lock.cpp gives the argument; tests/test_file_lock.cpp races it).
#pragma once
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <string>

#include "engine/config.hpp"  // InputError, which the constructor throws

namespace slipfork {

class FileLock {
 public:
  // Takes PATH.lock or throws InputError: "PATH is being written by another
  // slipfork process (it holds PATH.lock)" when another FileLock holds it,
  // "PATH.lock: cannot create the lock file (CAUSE)" when it cannot be
  // opened; both leave the process to exit 2.
  explicit FileLock(const std::string& path);
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  // Removes PATH.lock while still holding it, so a finished or failed run
  // leaves nothing behind, then releases it.
  ~FileLock();

  // Test seam: when set, called between opening PATH.lock and locking it,
  // the window in which another process may remove and recreate the file.
  static inline void (*after_open_for_testing)() = nullptr;

 private:
  std::string name_;
  int fd_ = -1;
};

}  // namespace slipfork
