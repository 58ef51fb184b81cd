// The inputs a user hands to the tools, each as a parser the fuzzers (scripts/fuzz.sh) call on
// arbitrary bytes: a file of that kind is written with the bytes and read back by the
// project's own reader, exactly as the tools read it. A reader may refuse the bytes (it must,
// nearly always); it must never crash, hang or read out of bounds.
#ifndef RBA_FUZZ_PARSERS_H_
#define RBA_FUZZ_PARSERS_H_

#include <cstddef>
#include <cstdint>
#include <string>

namespace rba {
namespace fuzz {

struct Parser {
  const char* name;  // As in the fuzzer's name: fuzz_<name>.
  // Reads `path` with the project's reader; true if it was accepted.
  bool (*read)(const std::string& path);
  // Where the bytes go inside a dataset folder prepared by Prepare (the reader opens the
  // folder, so the file must sit at its place in the layout).
  const char* file;
};

// The parser named `name`; null if there is none.
const Parser* FindParser(const std::string& name);

// Makes a temporary folder holding a small valid dataset of every layout (a 64x48 image, lists,
// calibrations); returns its path. Called once per process.
std::string Prepare();

// Writes the bytes to `root/parser.file` and reads it with the parser.
bool Run(const Parser& parser, const std::string& root, const uint8_t* data, size_t size);

}  // namespace fuzz
}  // namespace rba

#endif  // RBA_FUZZ_PARSERS_H_
