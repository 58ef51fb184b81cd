// Writing a file so that a reader sees either its earlier contents or the new ones, never a
// part: the contents go to a unique temporary beside the target (created exclusively, as mkstemp
// does: "<path>.tmp.XXXXXX", on the same file system), which is then renamed over it. The one
// writer of every output file of the library and the tools. Not synced to disk: the guarantee is
// against a failure or an interrupt of the program, not against a power cut.
#ifndef RBA_ATOMIC_FILE_H_
#define RBA_ATOMIC_FILE_H_

#include <cstddef>
#include <string>

namespace rba {

// Writes `contents` to `path` through a temporary and a rename; false with
// "cannot write <path>: <the system's reason>" in *error (if not null), and no temporary left.
bool WriteFileAtomically(const std::string& path, const std::string& contents, std::string* error);

// The two halves of WriteFileAtomically, for a set of files that are all written before any
// is renamed into place (tools/output_set.h): Write leaves the contents in the temporary,
// Commit renames it over the target. A temporary not committed is removed by Discard or the
// destructor.
class AtomicFile {
 public:
  AtomicFile() = default;
  ~AtomicFile() { Discard(); }
  AtomicFile(AtomicFile&& other) noexcept;
  AtomicFile& operator=(AtomicFile&& other) noexcept;
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Fails (nothing left behind) when `path` is a directory, its directory does not exist or
  // cannot be written, or the data cannot be written in full. Discards an earlier temporary.
  bool Write(const std::string& path, const void* data, size_t size, std::string* error);
  // Renames the temporary over the target; false (temporary removed) on failure.
  bool Commit(std::string* error);
  // Removes the temporary, if any.
  void Discard();

  const std::string& path() const { return path_; }
  // Empty when nothing is pending.
  const std::string& temporary_path() const { return temporary_; }

 private:
  std::string path_;
  std::string temporary_;
};

}  // namespace rba

#endif  // RBA_ATOMIC_FILE_H_
