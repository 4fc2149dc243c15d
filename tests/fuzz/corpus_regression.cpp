// Runs every input of a fuzz corpus (tests/fuzz/corpus/TARGET) through the
// target's entry function in the normal build: the seeds and every input a
// fuzzing run found stay regression tests. Exit 0 when each input ends
// normally or as an InputError; an uncaught exception fails the test (a crash
// fails it too, and the sanitizer build reports memory errors).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <vector>

#include "fuzz_entries.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: fuzz_corpus_regression TARGET CORPUS_DIR\n";
    return 2;
  }
  const auto entry = reglab::fuzz::entry(argv[1]);
  if (!entry) {
    std::cerr << "unknown fuzz target '" << argv[1] << "'\n";
    return 2;
  }
  spdlog::set_level(spdlog::level::off);  // loaders warn on odd inputs; the verdict is the exit code
  std::vector<fs::path> inputs;
  for (const auto& e : fs::directory_iterator(argv[2]))
    if (e.is_regular_file()) inputs.push_back(e.path());
  std::sort(inputs.begin(), inputs.end());
  if (inputs.empty()) {
    std::cerr << "no inputs in " << argv[2] << "\n";
    return 1;
  }
  int failed = 0;
  for (const auto& p : inputs) {
    std::ifstream in(p, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    try {
      entry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
    } catch (const std::exception& e) {
      std::cerr << p.string() << ": uncaught " << e.what() << "\n";
      ++failed;
    }
  }
  std::cout << inputs.size() << " inputs, " << failed << " failed\n";
  return failed ? 1 : 0;
}
