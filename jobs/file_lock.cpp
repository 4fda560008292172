// Why at most one FileLock holds PATH.lock at any moment, in any interleaving.
//
// A process holds the lock once it has flock(LOCK_EX)ed an open file
// description of PATH.lock AND then found (fstat of its fd against stat of
// the path) that the path still names that inode; it stays a holder until its
// destructor. The only code that removes PATH.lock is a holder's destructor,
// which removes it before releasing the flock (and only when the path still
// names its own inode). So while P holds inode X, the path names X: nobody
// else can hold X (flock is exclusive per inode), hence nobody else can
// remove the name, and O_CREAT never replaces an existing name. Suppose P
// (inode X, verified at time tp) and Q (inode Y, verified at tq > tp) hold at
// once. X != Y, since both hold an exclusive flock; so the path changed
// from X between tp and tq, i.e. X was removed by a holder of X, i.e. by P in
// its destructor, and P was no longer holding at tq. Contradiction.
//
// A process that opened the file before its holder removed it may still lock
// the removed inode: it then sees that the path names another inode (or
// none), closes and retries. Its retry can only acquire or be refused on the
// inode the path names at that moment, so it is never refused because of a
// stale inode alone: a refusal means the current PATH.lock was locked when
// we tried, by a holder or by a process that is about to become one (nobody
// can remove a name that is current while it is locked).
//
// flock, not fcntl: fcntl locks belong to the process (a second FileLock in
// the same process would be granted, and closing any fd on the file drops
// them); flock locks belong to the open file description, and O_CLOEXEC keeps
// that description out of any program the writer starts.
#include "jobs/file_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "engine/config.hpp"

namespace slipfork {
namespace {

// Whether the path still names the inode open on fd.
bool names_inode(const std::string& name, int fd) {
  struct stat held {}, named {};
  if (::fstat(fd, &held) != 0) return false;
  if (::stat(name.c_str(), &named) != 0) return false;  // removed (ENOENT), or unreadable
  return held.st_dev == named.st_dev && held.st_ino == named.st_ino;
}

}  // namespace

FileLock::FileLock(const std::string& path) : name_(path + ".lock") {
  const std::string busy = path + " is being written by another slipfork process (it holds " + name_ + ")";
  // Each retry follows a removal of PATH.lock by a holder that then let go;
  // this many in a row means writers keep coming and going: say it is busy.
  constexpr int kMaxAttempts = 10000;
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    const int fd = ::open(name_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) throw InputError(name_ + ": cannot create the lock file (" + std::strerror(errno) + ")");
    if (after_open_for_testing != nullptr) after_open_for_testing();
    int rc;
    do rc = ::flock(fd, LOCK_EX | LOCK_NB);
    while (rc != 0 && errno == EINTR);
    const int err = rc == 0 ? 0 : errno;
    if (rc != 0 && err != EWOULDBLOCK) {
      ::close(fd);
      throw InputError(name_ + ": cannot lock the lock file (" + std::strerror(err) + ")");
    }
    const bool current = names_inode(name_, fd);
    if (rc == 0 && current) {
      fd_ = fd;
      return;
    }
    // Locked a removed inode, or found one locked that is no longer the
    // path's: neither says anything about the current file. Never remove a
    // file we do not hold: just close.
    ::close(fd);
    if (!current) continue;
    throw InputError(busy);  // the current PATH.lock is held
  }
  throw InputError(busy);
}

FileLock::~FileLock() {
  // Still held here: the path names our inode unless someone outside
  // slipfork removed it (then it may name another writer's file: leave it).
  if (names_inode(name_, fd_)) ::unlink(name_.c_str());
  ::close(fd_);
}

}  // namespace slipfork
