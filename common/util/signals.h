#pragma once
// Graceful stop (docs/RELIABILITY.md): SIGTERM is what Slurm sends at a time limit and what
// `scancel` sends; SIGINT is Ctrl-C. A stage that can keep its finished work installs a
// StopOnSignal for the duration of its main loop, polls StopRequested() between items, seals
// what it has and throws Interrupted, which RunStage maps to exit code 128 + signal. A second
// signal kills at once (the handler is one-shot). Stages without a StopOnSignal keep the
// default action; their per-item resume covers a kill.

#include <string>

#include "common/util/error.h"

namespace vloc {

class StopOnSignal {
 public:
  StopOnSignal();   // installs the one-shot handler for SIGTERM and SIGINT
  ~StopOnSignal();  // restores the default action
  StopOnSignal(const StopOnSignal&) = delete;
  StopOnSignal& operator=(const StopOnSignal&) = delete;
};

// The signal received since the StopOnSignal was installed, or 0.
int StopRequested();

// Thrown by a stage that stopped on a signal after keeping its finished work.
class Interrupted : public Error {
 public:
  Interrupted(int signal, const std::string& what) : Error(what), signal_(signal) {}
  int signal() const { return signal_; }

 private:
  int signal_;
};

}  // namespace vloc
