#pragma once
// Live capture from a Kinect V2 through libfreenect2 (built only when CMake
// finds it; otherwise open_live() explains how to get it).
#include <memory>
#include <optional>
#include <string>

#include "reglab/types.hpp"

namespace reglab::kinect2 {

class Live {
 public:
  virtual ~Live() = default;
  // The next registered depth + colour frame as an organized 512x424 cloud.
  virtual std::optional<Frame> grab() = 0;
};

std::unique_ptr<Live> open_live(const std::string& serial);

}  // namespace reglab::kinect2
