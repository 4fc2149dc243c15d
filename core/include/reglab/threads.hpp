#pragma once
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

}  // namespace reglab
