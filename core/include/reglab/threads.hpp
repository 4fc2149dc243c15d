#pragma once
#include <future>
#include <utility>

// The thread budget (DESIGN 4): one budget per process, split by whoever runs
// things concurrently (the pipeline's two sides, a study's jobs). A plugin's
// `threads: 0` means "this thread's share of the budget", never "all cores"
// behind the caller's back, so concurrent work does not oversubscribe the machine.
namespace reglab {

// Cores of this machine (at least 1).
int hardware_threads();
// The process budget: hardware_threads() unless set (CLI `--threads`, a study worker).
int process_thread_budget();
void set_process_thread_budget(int n);  // n <= 0 restores hardware_threads()
// The calling thread's budget: the innermost ThreadBudget scope on this thread,
// else the process budget.
int thread_budget();

// Sets the calling thread's budget for its lifetime (nests; restores on exit).
class ThreadBudget {
 public:
  explicit ThreadBudget(int n);
  ~ThreadBudget();
  ThreadBudget(const ThreadBudget&) = delete;
  ThreadBudget& operator=(const ThreadBudget&) = delete;

 private:
  int previous_;
};

// Splits `budget` between `parts` concurrent workers: part i gets its share,
// at least 1 (parts beyond the budget then share cores, which callers avoid by
// running them one after another when budget < parts).
int budget_share(int budget, int parts, int i);

// Runs a() and b() concurrently, each on its half of the calling thread's budget,
// when that budget allows two workers; one after the other otherwise. Returns
// (a(), b()). Used wherever the two sides of a pair are prepared.
template <class A, class B>
auto run_both(A a, B b) {
  const int budget = thread_budget();
  if (budget < 2) {
    auto ra = a();
    return std::make_pair(std::move(ra), b());
  }
  auto other = std::async(std::launch::async, [&] {
    ThreadBudget scope(budget_share(budget, 2, 1));
    return b();
  });
  ThreadBudget scope(budget_share(budget, 2, 0));
  auto ra = a();
  return std::make_pair(std::move(ra), other.get());
}

}  // namespace reglab
