#include "rba/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>
#include <utility>

namespace rba {
namespace {

bool Fail(const std::string& path, int error_number, std::string* error) {
  if (error != nullptr) *error = "cannot write " + path + ": " + std::strerror(error_number);
  return false;
}

// Writes all of `data` to `fd`, retrying short writes and EINTR; errno on failure.
bool WriteAll(int fd, const char* data, size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    data += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}

// Creates "<path>.tmp.XXXXXX" with six random characters, exclusively (as mkstemp does, but
// with mode 0666 less the umask, as any file the user makes, where mkstemp gives 0600); the
// descriptor, or -1 with errno.
int CreateUnique(const std::string& path, std::string* temporary) {
  static constexpr char kAlphabet[] =
      "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
  static std::atomic<unsigned long long> counter{0};
  std::mt19937_64 random(std::random_device{}() ^
                         (static_cast<unsigned long long>(::getpid()) << 32) ^
                         counter.fetch_add(1));
  for (int attempt = 0; attempt < 100; ++attempt) {
    *temporary = path + ".tmp.";
    for (int i = 0; i < 6; ++i) *temporary += kAlphabet[random() % (sizeof(kAlphabet) - 1)];
    const int fd = ::open(temporary->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0 || errno != EEXIST) return fd;
  }
  errno = EEXIST;
  return -1;
}

}  // namespace

AtomicFile::AtomicFile(AtomicFile&& other) noexcept
    : path_(std::move(other.path_)), temporary_(std::move(other.temporary_)) {
  other.temporary_.clear();
}

AtomicFile& AtomicFile::operator=(AtomicFile&& other) noexcept {
  if (this != &other) {
    Discard();
    path_ = std::move(other.path_);
    temporary_ = std::move(other.temporary_);
    other.temporary_.clear();
  }
  return *this;
}

bool AtomicFile::Write(const std::string& path, const void* data, size_t size, std::string* error) {
  Discard();
  path_ = path;
  struct stat info;
  if (::stat(path.c_str(), &info) == 0 && S_ISDIR(info.st_mode)) return Fail(path, EISDIR, error);
  std::string temporary;
  const int fd = CreateUnique(path, &temporary);
  if (fd < 0) return Fail(path, errno, error);
  bool ok = WriteAll(fd, static_cast<const char*>(data), size);
  int saved = errno;
  if (::close(fd) != 0 && ok) {
    ok = false;
    saved = errno;
  }
  if (!ok) {
    ::unlink(temporary.c_str());
    return Fail(path, saved, error);
  }
  temporary_ = std::move(temporary);
  return true;
}

bool AtomicFile::Commit(std::string* error) {
  if (temporary_.empty()) return Fail(path_, ENOENT, error);
  if (std::rename(temporary_.c_str(), path_.c_str()) != 0) {
    const int saved = errno;
    Discard();
    return Fail(path_, saved, error);
  }
  temporary_.clear();
  return true;
}

void AtomicFile::Discard() {
  if (temporary_.empty()) return;
  ::unlink(temporary_.c_str());
  temporary_.clear();
}

bool WriteFileAtomically(const std::string& path, const std::string& contents, std::string* error) {
  AtomicFile file;
  return file.Write(path, contents.data(), contents.size(), error) && file.Commit(error);
}

}  // namespace rba
