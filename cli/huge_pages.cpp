// The command's heap on transparent huge pages (issue 20), by re-running the
// same executable with glibc's malloc tunables `glibc.malloc.hugetlb=1`,
// `top_pad` and `mmap_threshold` (kAdd, below) added to GLIBC_TUNABLES (glibc
// reads its tunables only at start-up; there is no call that sets one later).
// With hugetlb=1, malloc advises the kernel (madvise MADV_HUGEPAGE) to back its
// large mappings and heap growth with 2 MB pages. A registration allocates
// clouds, grids, trees and tracks of tens of megabytes that it touches once
// each: on Debian 12's default THP mode ("madvise"), every 4 kB page of them is
// a page fault, and the k-d tree and grid searches miss the TLB. Measured with
// hugetlb=1 alone on a simulated room pair (default pipeline, 2 threads, 5
// alternating runs): `reglab run` wall 0.82 -> 0.72 s, the stages 0.74 -> 0.67
// s, the refine stage 0.19 -> 0.155 s; the same bits. kAdd says what the other
// two add.
//
// Nothing is done when the hugetlb tunable is already set (by the user, or by
// this code before the exec), for commands that allocate little (--help, --version,
// plugins, validate, merge), when THP is not in "madvise" mode ("always" gives
// huge pages without advice; "never" gives none), under valgrind (the exec
// would leave it) or a sanitizer (its own allocator), or with
// REGLAB_HUGE_PAGES=0. exec keeps the process id, arguments, open files and
// the rest of the environment; when it fails the command runs as it is.
//
// The check runs from the executable's .preinit_array, before any shared
// library's initializers, with the C library alone (no iostreams, no
// std::string: their initializers have not run; the environment from envp),
// leaving its reason in a literal. The second start costs 7 ms (`reglab
// --version` forced through it: 10 -> 17 ms, the dynamic linker mapping 37
// libraries again); a registration of two 12-thousand-point scans still gains
// (bench/startup.py: run 0.079 -> 0.074 s, its stages 0.061 -> 0.049 s).
#include "huge_pages.hpp"

#include <fcntl.h>
#include <sys/auxv.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>

namespace reglab::cli {

namespace {

bool contains(const char* text, const char* word) { return text && std::strstr(text, word) != nullptr; }

// THP's mode, as /sys says it: "always [madvise] never" is madvise
bool thp_madvise_mode() {
  const int fd = open("/sys/kernel/mm/transparent_hugepage/enabled", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  char line[128] = {};
  const ssize_t n = read(fd, line, sizeof line - 1);
  close(fd);
  return n > 0 && std::strstr(line, "[madvise]") != nullptr;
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

// why the heap is or is not on huge pages; set once, before main
const char* g_reason = "not asked for: the check did not run";

// What the re-run adds to GLIBC_TUNABLES, each unless the user's value names it.
//  - hugetlb=1: malloc advises MADV_HUGEPAGE on the main heap's growth and on
//    its large mappings.
//  - top_pad=64 MiB: the heap grows (and trims) 64 MiB at a time. A thread's
//    heap (the pipeline's second side runs on its own thread, hence its own
//    malloc arena) is advised only where it is created read-write, so with the
//    default pad it grew in pages without huge pages: 11 thousand page faults
//    for a capture pair on 2 threads, 800 with the pad. On the main heap the pad
//    stops malloc returning freed memory to the kernel only to fault it in again.
//  - mmap_threshold=32 MiB (glibc's largest): setting top_pad fixes the mmap
//    threshold, at 128 KiB unless set; blocks of 128 KiB to 2 MiB would then be
//    fresh 4 KiB-page mappings each time. They come from the heap instead.
// Measured against hugetlb=1 alone (default pipeline, 2 threads, median of 5
// alternating runs, `reglab run` wall, the re-run included): room pair 0.70 ->
// 0.58 s, capture pair 0.43 -> 0.37 s, mOSD learn17 moved 0.14 -> 0.09 s; peak
// memory 116 -> 125 MB, 89 -> 100 MB, 54 -> 59 MB. The same bits.
struct Tunable {
  const char* name;
  const char* setting;
};
constexpr Tunable kAdd[] = {{"glibc.malloc.hugetlb", "glibc.malloc.hugetlb=1"},
                            {"glibc.malloc.top_pad", "glibc.malloc.top_pad=67108864"},
                            {"glibc.malloc.mmap_threshold", "glibc.malloc.mmap_threshold=33554432"}};

// envp's value of `name`, or null. The environment is read from the array the
// dynamic linker hands the .preinit_array functions, not through getenv and
// setenv (a first version that used them at this point never ended: it re-ran
// itself over and over; I did not find out why, and envp needs no answer)
const char* env_value(char** envp, const char* name) {
  const size_t n = std::strlen(name);
  for (char** e = envp; e && *e; ++e)
    if (std::strncmp(*e, name, n) == 0 && (*e)[n] == '=') return *e + n + 1;
  return nullptr;
}

// Commands that allocate little (help, version, listing plugins, validating a
// file, merging shards' tables) are not worth the second start (7 ms).
bool allocates_little(int argc, char** argv) {
  const char* command = nullptr;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    if (std::strcmp(a, "--help") == 0 || std::strcmp(a, "-h") == 0 || std::strcmp(a, "--version") == 0) return true;
    if (a[0] == '-') {
      // the global options that take a separate value
      if ((std::strcmp(a, "--plugin-path") == 0 || std::strcmp(a, "--threads") == 0) && i + 1 < argc) ++i;
      continue;
    }
    if (!command) command = a;
  }
  if (!command) return true;  // no command: CLI11's message
  for (const char* quick : {"plugins", "validate", "merge"})
    if (std::strcmp(command, quick) == 0) return true;
  return false;
}

void reexec_with_huge_pages(int argc, char** argv, char** envp) {
#if defined(__linux__) && defined(__GLIBC__)
  if (kSanitized) {
    g_reason = "not used: a sanitizer build (its own allocator)";
    return;
  }
  // once only: a set-user-ID start (where the C library may drop the tunable)
  // or anything else that loses it must not make this a loop
  if (getauxval(AT_SECURE) != 0) {
    g_reason = "not used: a secure (set-user-ID) start";
    return;
  }
  const char* setting = env_value(envp, "REGLAB_HUGE_PAGES");
  if (setting && std::strcmp(setting, "0") == 0) {
    g_reason = "not used: REGLAB_HUGE_PAGES=0";
    return;
  }
  const char* tunables = env_value(envp, "GLIBC_TUNABLES");
  if (contains(tunables, "glibc.malloc.hugetlb")) {
    g_reason = nullptr;  // "as GLIBC_TUNABLES sets", read again when asked
    return;
  }
  if (env_value(envp, "REGLAB_HUGE_PAGES_RERUN")) {
    g_reason = "not used: the re-run did not keep the tunable";
    return;
  }
  if (allocates_little(argc, argv)) {
    g_reason = "not asked for: this command allocates little";
    return;
  }
  if (contains(env_value(envp, "LD_PRELOAD"), "vgpreload")) {
    g_reason = "not used: under valgrind";
    return;
  }
  if (!thp_madvise_mode()) {
    g_reason = "not asked for: the kernel's THP mode is not madvise";
    return;
  }
  // the environment as it is, with GLIBC_TUNABLES extended (or added): the
  // tunables of kAdd that the user's value does not name
  static const char kName[] = "GLIBC_TUNABLES=";
  size_t count = 0;
  while (envp && envp[count]) ++count;
  const size_t before = tunables ? std::strlen(tunables) : 0;
  size_t extra = 0;
  for (const Tunable& t : kAdd) extra += std::strlen(t.setting) + 1;
  char** env = static_cast<char**>(std::malloc((count + 3) * sizeof(char*)));
  char* value = static_cast<char*>(std::malloc(sizeof kName + before + extra + 1));
  if (!env || !value) {
    std::free(env);
    std::free(value);
    g_reason = "not used: out of memory";
    return;
  }
  char* p = value;
  std::memcpy(p, kName, sizeof kName - 1), p += sizeof kName - 1;
  if (tunables) std::memcpy(p, tunables, before), p += before;
  for (const Tunable& t : kAdd) {
    if (contains(tunables, t.name)) continue;
    if (p != value + sizeof kName - 1) *p++ = ':';
    const size_t n = std::strlen(t.setting);
    std::memcpy(p, t.setting, n), p += n;
  }
  *p = '\0';
  size_t k = 0;
  for (size_t i = 0; i < count; ++i)
    if (std::strncmp(envp[i], kName, sizeof kName - 1) != 0) env[k++] = envp[i];
  env[k++] = value;
  static char kRerun[] = "REGLAB_HUGE_PAGES_RERUN=1";
  env[k++] = kRerun;
  env[k] = nullptr;
  execve("/proc/self/exe", argv, env);
  // the exec failed: run without huge pages, the environment untouched
  std::free(env);
  std::free(value);
  g_reason = "not used: re-running /proc/self/exe failed";
#else
  (void)argc;
  (void)argv;
  (void)envp;
  g_reason = "not used: not Linux with glibc";
#endif
}

}  // namespace

std::string huge_pages_state() {
  unsetenv("REGLAB_HUGE_PAGES_RERUN");  // the re-run's marker is not for the command's children
  if (g_reason) return g_reason;
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  return std::string("as GLIBC_TUNABLES=") + (tunables ? tunables : "") + " sets";
}

}  // namespace reglab::cli

// run by the dynamic linker before any library's initializers (executables only)
__attribute__((section(".preinit_array"), used)) static void (*const reglab_preinit_huge_pages)(int, char**, char**) =
    reglab::cli::reexec_with_huge_pages;
