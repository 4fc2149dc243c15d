#pragma once

#include <string>

namespace reglab::cli {

// The command re-runs itself (same arguments, same process) with glibc's malloc
// told to use transparent huge pages, before main, when that helps and is not
// set already (huge_pages.cpp says when). This says which, for the debug log,
// and takes the re-run's marker (REGLAB_HUGE_PAGES_RERUN) out of the
// environment so the command's children start as the user started reglab:
// call it once, in main, before any work.
std::string huge_pages_state();

}  // namespace reglab::cli
