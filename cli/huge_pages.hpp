#pragma once

#include <string>

namespace reglab::cli {

// The command re-runs itself (same arguments, same process) with glibc's malloc
// told to use transparent huge pages, before main, when that helps and is not
// set already (huge_pages.cpp says when). This says which, for the debug log.
std::string huge_pages_state();

}  // namespace reglab::cli
