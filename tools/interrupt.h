// SIGINT and SIGTERM for a tool that keeps its work when interrupted. The first signal is only
// recorded (an atomic flag): the tool sees it between two steps (rba_reconstruct: between two
// frames), finishes what it holds, writes its outputs and exits 128 + the signal (130, 143).
// A second signal exits at once (_exit(128 + signal)), after a line on stderr, so that the
// folder keeps the earlier complete output set: the new set is only temporaries until its
// commit (tools/output_set.h). During the commit itself (a few renames) a second signal waits
// for it to end, so that the folder never holds a mixed set.
#ifndef TOOLS_INTERRUPT_H_
#define TOOLS_INTERRUPT_H_

namespace rba {

// Installs the handlers; `program` (static storage) names the tool in the second signal's line.
void InstallInterruptHandlers(const char* program);

// The first signal received (SIGINT or SIGTERM), 0 while none.
int InterruptSignal();

// Brackets an output set's commit (see above). If a second signal arrived during it, the
// destructor exits with it.
class InterruptCommitGuard {
 public:
  InterruptCommitGuard();
  ~InterruptCommitGuard();
  InterruptCommitGuard(const InterruptCommitGuard&) = delete;
  InterruptCommitGuard& operator=(const InterruptCommitGuard&) = delete;
};

}  // namespace rba

#endif  // TOOLS_INTERRUPT_H_
