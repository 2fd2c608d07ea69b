#include "common/util/signals.h"

#include <atomic>
#include <csignal>

namespace vloc {
namespace {

std::atomic<int> g_stop_signal{0};

extern "C" void OnStopSignal(int signal) { g_stop_signal.store(signal); }

void Install(int signal, void (*handler)(int), int flags) {
  struct sigaction action {};
  action.sa_handler = handler;
  sigemptyset(&action.sa_mask);
  action.sa_flags = flags;
  sigaction(signal, &action, nullptr);
}

}  // namespace

StopOnSignal::StopOnSignal() {
  g_stop_signal.store(0);
  for (int s : {SIGTERM, SIGINT}) Install(s, OnStopSignal, SA_RESETHAND | SA_RESTART);
}

StopOnSignal::~StopOnSignal() {
  for (int s : {SIGTERM, SIGINT}) Install(s, SIG_DFL, 0);
}

int StopRequested() { return g_stop_signal.load(); }

}  // namespace vloc
