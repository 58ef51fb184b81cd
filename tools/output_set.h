// The outputs of one run of a tool, written as a set, so that a folder never holds the files of
// two runs beside a report that claims them.
//
// Each file goes to a unique temporary beside its target when it is added (rba/atomic_file.h);
// Commit then removes the earlier report, renames every file into place, removes what an
// earlier run left under the tool's other output names (and temporaries of a killed run), and
// renames the report in last, with "complete": true. So:
//  - a failure before Commit (a file that cannot be written, a failed run, an exit) leaves the
//    folder as it was, an earlier complete set included; the destructor removes the
//    temporaries (only _exit leaves them, and the next Commit into the folder removes them);
//  - a failure during Commit (a rename or a removal refused) leaves report.json with
//    "complete": false and "error", never a report of success beside a mixed set.
#ifndef TOOLS_OUTPUT_SET_H_
#define TOOLS_OUTPUT_SET_H_

#include <string>
#include <vector>

#include "rba/atomic_file.h"
#include "tools/json_report.h"

namespace rba {

// mkdir -p; false with the path in *error.
bool MakeDirectories(const std::string& path, std::string* error);

class OutputSet {
 public:
  // `directory`: the outputs' folder, names relative to it; empty: each name is a path of its
  // own (rba_solve's --report, --output) and nothing is removed. `known_outputs`: fnmatch(3)
  // patterns, relative to the folder, of every file the tool writes there, its report's
  // included; only such files are ever removed.
  OutputSet(std::string directory, std::vector<std::string> known_outputs);

  // Creates the folder if missing and checks that a file can be created in it (a probe,
  // removed): for the start of a run, so that an unwritable folder is refused before any work.
  // False with a message naming the folder.
  bool CheckWritable(std::string* error) const;

  // Writes `contents` for `name` to a temporary now (creating the name's folders); false with
  // a message naming the path. A name added again replaces the earlier contents.
  bool Add(const std::string& name, const std::string& contents, std::string* error);

  // Writes the set as described above, the report (when `report_name` is not empty) with
  // "complete": true added. False with a message; see above for what is left.
  bool Commit(const std::string& report_name, JsonReport report, std::string* error);

  // Removes the pending temporaries: the folder stays as it was.
  void Discard() { pending_.clear(); }

  std::string PathOf(const std::string& name) const;
  // The names added so far, each once, in the order first added (the report is not one).
  const std::vector<std::string>& names() const { return names_; }

 private:
  // The earlier outputs and temporaries under the known names that this set does not hold;
  // false with a message on the first that cannot be removed.
  bool RemoveStale(const std::vector<std::string>& written, const std::string& keep,
                   std::string* error) const;

  std::string directory_;
  std::vector<std::string> known_outputs_;
  std::vector<AtomicFile> pending_;
  std::vector<std::string> names_;
};

}  // namespace rba

#endif  // TOOLS_OUTPUT_SET_H_
