#include "tools/interrupt.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>

namespace rba {
namespace {

// Only lock-free atomics are touched by the handler (which may run on any thread).
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free ints");

enum Phase : int { kWorking = 0, kCommitting = 1, kExiting = 2 };

std::atomic<int> first_signal{0};
std::atomic<int> phase{kWorking};
std::atomic<int> deferred_signal{0};
const char* program_name = "";

// "<program>: <message>" in one write(), so that it cannot interleave with another thread's
// output (a write of under PIPE_BUF bytes to a pipe is atomic); async-signal-safe.
void WriteStderr(const char* message) {
  char line[512];
  const size_t program = std::min(std::strlen(program_name), size_t{128});
  const size_t text = std::min(std::strlen(message), sizeof(line) - program - 2);
  std::memcpy(line, program_name, program);
  line[program] = ':';
  line[program + 1] = ' ';
  std::memcpy(line + program + 2, message, text);
  ssize_t ignored = ::write(STDERR_FILENO, line, program + 2 + text);
  (void)ignored;
}

extern "C" void OnInterrupt(int signal) {
  int none = 0;
  if (first_signal.compare_exchange_strong(none, signal)) return;  // The tool takes it from here.
  int working = kWorking;
  if (phase.compare_exchange_strong(working, kExiting)) {
    WriteStderr("second signal, exiting at once (the earlier outputs are left as they were)\n");
    ::_exit(128 + signal);
  }
  deferred_signal.store(signal);  // A commit is running: its guard exits when it is done.
}

}  // namespace

void InstallInterruptHandlers(const char* program) {
  program_name = program;
  struct sigaction action;
  std::memset(&action, 0, sizeof(action));
  action.sa_handler = OnInterrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;  // Reads and writes in progress go on.
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

int InterruptSignal() { return first_signal.load(); }

InterruptCommitGuard::InterruptCommitGuard() {
  int working = kWorking;
  if (!phase.compare_exchange_strong(working, kCommitting)) {
    for (;;) ::pause();  // A second signal's handler is exiting the process in another thread.
  }
}

InterruptCommitGuard::~InterruptCommitGuard() {
  phase.store(kWorking);
  const int signal = deferred_signal.load();
  if (signal != 0) {
    WriteStderr("second signal, exiting after writing the outputs\n");
    ::_exit(128 + signal);
  }
}

}  // namespace rba
