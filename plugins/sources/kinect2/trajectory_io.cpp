// The TUM list reader of the kinect2 replay, apart from the plugin so the fuzz
// targets (tests/fuzz) call exactly the code the plugin runs. Trajectories are
// read by the core's one parser (reglab/trajectory_io.hpp).
#include "trajectory_io.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "reglab/errors.hpp"
#include "reglab/input_output.hpp"

namespace fs = std::filesystem;

namespace reglab::kinect2 {

// TUM list files (rgb.txt, depth.txt): "timestamp filename" a line.
std::vector<Stamped> read_list(const std::string& file) {
  check_text_file_size(file);
  std::ifstream in(file);
  if (!in) throw InputError("cannot open the list file", "a TUM folder has rgb.txt and depth.txt", {file});
  std::vector<Stamped> out;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (blank_or_comment(line)) continue;
    std::istringstream ls(line);
    std::string ts, name, extra;
    ls >> ts >> name;
    char* end = nullptr;
    const double t = std::strtod(ts.c_str(), &end);
    if (ts.empty() || *end != '\0' || name.empty() || (ls >> extra))
      throw InputError("malformed line (expected 'timestamp filename')", "write one 'timestamp path' pair a line",
                       {file, no, 0});
    // strtod reads "nan", "inf" and 1e400 (as inf): such a stamp matches no other
    // and would silently drop or mis-pair the frame
    if (!std::isfinite(t))
      throw InputError("timestamp '" + ts + "' is not a finite number", "write the time in seconds, e.g. 1305031102.175304",
                       {file, no, 0});
    out.push_back({t, name, no});
  }
  return out;
}

}  // namespace reglab::kinect2
