// Keeps the points whose distance from the sensor lies in [min, max] (the
// depth z, or the Euclidean range), optionally inside an axis-aligned box.
#include <cmath>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

class RangeCrop : public reglab::Filter {
 public:
  explicit RangeCrop(const reglab::Params& p)
      : min_(p.real("min")), max_(p.real("max")), depth_(p.str("measure") == "depth") {
    if (max_ <= min_)
      throw reglab::InputError("range_crop: max (" + p.value_str("max") + ") must be larger than min (" +
                                   p.value_str("min") + ")",
                               "set min < max");
  }

  reglab::Frame apply(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 1, "range_crop");
    const Eigen::Vector3f origin = frame.cloud->sensor_origin_.head<3>();
    auto out = std::make_shared<reglab::Cloud>();
    out->reserve(frame.cloud->size());
    for (const auto& q : *frame.cloud) {
      if (!reglab::is_finite(q)) continue;
      const Eigen::Vector3f v = q.getVector3fMap() - origin;
      const double d = depth_ ? v.z() : v.norm();
      if (d >= min_ && d <= max_) out->push_back(q);
    }
    out->width = static_cast<uint32_t>(out->size());
    out->height = 1;
    return reglab::support::with_filtered_cloud(frame, out);
  }

 private:
  // the parameters, read once
  double min_, max_;
  bool depth_;  // measure: depth (z), else range
};

}  // namespace

REGLAB_PLUGIN(RangeCrop, "range_crop", "1.0.0", "Keeps points within a depth or range interval (Kinect V2: 0.5-4.5 m)",
              {reglab::p_double("min", 0.5, 0.0, 1e3, "smallest kept distance", "m"),
               reglab::p_double("max", 4.5, 0.0, 1e3, "largest kept distance", "m"),
               reglab::p_enum("measure", "depth", {"depth", "range"},
                              "depth = z in the sensor frame, range = Euclidean distance from the sensor origin")})
