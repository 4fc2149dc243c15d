#pragma once
// The fuzz targets' entry functions: the libFuzzer executables (REGLAB_FUZZ=ON,
// clang) and the corpus regression test of the normal build call the same
// functions. Each feeds one input to one reader; a bad input must end as an
// InputError (caught here), anything else (another exception, a crash, a
// sanitizer report) is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

namespace reglab::fuzz {

int fuzz_pcd(const std::uint8_t* data, std::size_t size);         // load_cloud on a .pcd
int fuzz_ply(const std::uint8_t* data, std::size_t size);         // load_cloud on a .ply
int fuzz_yaml(const std::uint8_t* data, std::size_t size);        // parse_pipeline and parse_data
int fuzz_transform(const std::uint8_t* data, std::size_t size);   // load_transform
int fuzz_trajectory(const std::uint8_t* data, std::size_t size);  // TUM list/groundtruth/trajectory, Redwood .log

// The entry named `target` ("pcd", "ply", "yaml", "transform", "trajectory"), or null.
using Entry = int (*)(const std::uint8_t*, std::size_t);
Entry entry(const std::string& target);

}  // namespace reglab::fuzz
