// One libFuzzer executable per target; REGLAB_FUZZ_ENTRY names the entry.
#include "fuzz_entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return reglab::fuzz::REGLAB_FUZZ_ENTRY(data, size);
}
