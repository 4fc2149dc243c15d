// The command's heap on transparent huge pages (issue 20), by re-running the
// same executable with glibc's malloc tunable `glibc.malloc.hugetlb=1` added to
// GLIBC_TUNABLES (glibc reads its tunables only at start-up; there is no call
// that sets one later). With the tunable, malloc advises the kernel
// (madvise MADV_HUGEPAGE) to back its large mappings and heap growth with 2 MB
// pages. A registration allocates clouds, grids, trees and tracks of tens of
// megabytes that it touches once each: on Debian 12's default THP mode
// ("madvise"), every 4 kB page of them is a page fault, and the k-d tree and
// grid searches miss the TLB. Measured on a simulated room pair (default
// pipeline, 2 threads, 5 alternating runs): `reglab run` wall 0.82 -> 0.72 s,
// the stages 0.74 -> 0.67 s, the refine stage 0.19 -> 0.155 s; the same bits.
//
// Nothing is done when the tunable is already set (by the user, or by this
// function before the exec), when THP is not in "madvise" mode ("always" gives
// huge pages without advice; "never" gives none), under valgrind (the exec
// would leave it) or a sanitizer (its own allocator), or with
// REGLAB_HUGE_PAGES=0. exec keeps the process id, arguments, open files and
// the rest of the environment; when it fails the command runs as it is.
#include "huge_pages.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

namespace reglab::cli {

namespace {

bool contains(const char* text, const char* word) { return text && std::strstr(text, word) != nullptr; }

bool thp_madvise_mode() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  return std::getline(in, line) && line.find("[madvise]") != std::string::npos;
}

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

}  // namespace

std::string use_huge_pages(char** argv) {
#if defined(__linux__) && defined(__GLIBC__)
  if (kSanitized) return "not used: a sanitizer build (its own allocator)";
  const char* setting = std::getenv("REGLAB_HUGE_PAGES");
  if (setting && std::strcmp(setting, "0") == 0) return "not used: REGLAB_HUGE_PAGES=0";
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (contains(tunables, "glibc.malloc.hugetlb")) return std::string("as GLIBC_TUNABLES=") + tunables + " sets";
  if (contains(std::getenv("LD_PRELOAD"), "vgpreload")) return "not used: under valgrind";
  if (!thp_madvise_mode()) return "not asked for: the kernel's THP mode is not madvise";
  const std::string before = tunables ? tunables : "";
  const std::string with = before.empty() ? "glibc.malloc.hugetlb=1" : before + ":glibc.malloc.hugetlb=1";
  if (setenv("GLIBC_TUNABLES", with.c_str(), 1) != 0) return "not used: setenv failed";
  execv("/proc/self/exe", argv);
  // the exec failed: run without huge pages, the environment as it was
  if (tunables)
    setenv("GLIBC_TUNABLES", before.c_str(), 1);
  else
    unsetenv("GLIBC_TUNABLES");
  return std::string("not used: re-running /proc/self/exe failed (") + std::strerror(errno) + ")";
#else
  (void)argv;
  return "not used: not Linux with glibc";
#endif
}

}  // namespace reglab::cli
