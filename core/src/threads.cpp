#include "reglab/threads.hpp"

#include <algorithm>
#include <atomic>
#include <thread>

namespace reglab {

namespace {
std::atomic<int> g_process_budget{0};
thread_local int t_budget = 0;  // 0 = no scope on this thread
}  // namespace

int hardware_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

int process_thread_budget() {
  const int b = g_process_budget.load();
  return b > 0 ? b : hardware_threads();
}

void set_process_thread_budget(int n) { g_process_budget.store(std::max(0, n)); }

int thread_budget() { return t_budget > 0 ? t_budget : process_thread_budget(); }

ThreadBudget::ThreadBudget(int n) : previous_(t_budget) { t_budget = std::max(1, n); }
ThreadBudget::~ThreadBudget() { t_budget = previous_; }

int budget_share(int budget, int parts, int i) {
  budget = std::max(1, budget);
  parts = std::max(1, parts);
  const int base = budget / parts, extra = budget % parts;
  return std::max(1, base + (i < extra ? 1 : 0));
}

}  // namespace reglab
