#pragma once
// Safe input and output: the sizes a file may declare before reglab allocates
// for it, output folders, and atomic file writes (core/src/io/input_output.cpp,
// output_dir.cpp). The range check of lengths given in "res" and lengths printed
// for people are in params.hpp.
#include <cstdint>
#include <string>
#include <vector>

#include "reglab/params.hpp"

namespace reglab {

// A header (PCD POINTS or compressed size, a PLY element count), a text file
// or a frame index over these limits is refused with an InputError (exit 2)
// before anything is allocated or read for it, so a corrupt or hostile file
// cannot take minutes and gigabytes to fail. The defaults are far beyond real
// inputs (a Kinect V2 frame is 217k points, a pipeline file a few KB); each can
// be raised with an environment variable, read once per process:
//   REGLAB_MAX_POINTS       points in one cloud                default 500,000,000
//   REGLAB_MAX_CLOUD_BYTES  point data of one cloud file       default 32 GiB
//   REGLAB_MAX_YAML_BYTES   one pipeline/data/study YAML file  default 4 MiB
//   REGLAB_MAX_TEXT_BYTES   one transform/trajectory/list file default 256 MiB
//   REGLAB_MAX_FRAME_INDEX  a --data frame index (sources read in order, so
//                           frame N costs N frames)            default 20,000
//   REGLAB_MAX_IMAGE_PIXELS pixels of one depth or colour image default 50,000,000
//                           (8K is 33 M; 50 M RGB decode to 150 MB)
struct InputLimits {
  std::uint64_t max_points = 500'000'000ULL;
  std::uint64_t max_cloud_bytes = 32ULL << 30;
  std::uint64_t max_yaml_bytes = 4ULL << 20;
  std::uint64_t max_text_bytes = 256ULL << 20;
  std::uint64_t max_frame_index = 20'000;
  std::uint64_t max_image_pixels = 50'000'000ULL;
};
// The limits in force (the defaults overridden by the environment variables).
const InputLimits& input_limits();
// Replaces the limits for this process (tests, embedding applications).
void set_input_limits(const InputLimits& limits);
// One line of a text file reglab reads (transforms, trajectories, list files):
// strips a '#' comment from `line` and says whether nothing but blanks is left.
bool blank_or_comment(std::string& line);

// Throws InputError naming `file` when it is bigger than max_text_bytes: a
// trajectory or list file that size is not one (and would take minutes to read).
void check_text_file_size(const std::string& file);


// Makes `dir` ready to receive `outputs` (file names inside it), or throws an
// InputError naming the path, with a fix (exit 2): -o empty, an existing file,
// under a file, a dangling link, a folder that cannot be created or written
// (a probe file tells permission, read-only mounts and quota apart), or an
// output that is a link, a folder or a special file. Every command calls it
// before its work, so a bad -o costs a second, not minutes and a raw error.
void prepare_output_dir(const std::string& dir, const std::vector<std::string>& outputs = {});

// Writes `text` to `path` atomically: a temporary file in the same folder,
// fsync, rename over `path` (a symbolic link named `path` is replaced, never
// written through; a reader sees the old or the complete new file). save_cloud
// (cloud.hpp) writes clouds the same way. Throws RuntimeError on failure and
// InputError when `path` is a directory.
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace reglab
