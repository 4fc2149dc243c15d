#pragma once

#include <string>

namespace reglab::cli {

// Re-runs this executable (same arguments, same process) with glibc's malloc
// told to use transparent huge pages, when that helps and is not set already
// (huge_pages.cpp says when); returns when nothing is to be done or the exec
// failed, with one line saying which (logged at debug level). Call first in
// main, before any thread or output exists.
std::string use_huge_pages(char** argv);

}  // namespace reglab::cli
