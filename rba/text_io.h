// Small helpers shared by the text readers (BAL, trajectories, datasets), so that every reader
// reads lines and quotes bad tokens in its error messages the same way.
#ifndef RBA_TEXT_IO_H_
#define RBA_TEXT_IO_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace rba {

// The lines of a text file without their line ends ('\n' or "\r\n"). False with
// "<path>: cannot open: <reason>" or "<path>: read error" in *error (which may be null).
bool ReadTextLines(const std::string& path, std::vector<std::string>* lines, std::string* error);

// A token for an error message: in single quotes, shortened to 40 characters, with
// unprintable bytes replaced by '?'.
std::string QuoteToken(std::string_view token);

// Whole-token number parsing: false on an empty token, trailing characters, a non-finite double
// or an out-of-range integer.
bool ParseDouble(const std::string& token, double* value);
bool ParseInt64(const std::string& token, int64_t* value);

}  // namespace rba

#endif  // RBA_TEXT_IO_H_
