// A libFuzzer target for one parser of fuzz/parsers.h, chosen at build time
// (RBA_FUZZ_PARSER, the name in the fuzzer's name fuzz_<name>).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "fuzz/parsers.h"

#ifndef RBA_FUZZ_PARSER
#error "RBA_FUZZ_PARSER must name the parser"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const rba::fuzz::Parser* parser = [] {
    const rba::fuzz::Parser* found = rba::fuzz::FindParser(RBA_FUZZ_PARSER);
    if (found == nullptr) {
      std::fprintf(stderr, "no parser named '%s'\n", RBA_FUZZ_PARSER);
      std::abort();
    }
    return found;
  }();
  static const std::string root = rba::fuzz::Prepare();
  rba::fuzz::Run(*parser, root, data, size);
  return 0;
}
