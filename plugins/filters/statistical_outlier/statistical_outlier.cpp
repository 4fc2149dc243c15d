// Statistical outlier removal (Rusu et al. 2008, PCL StatisticalOutlierRemoval):
// drops points whose mean distance to their k neighbours is more than
// stddev_mul standard deviations above the cloud's mean.
#define PCL_NO_PRECOMPILE  // PCL's templates from their headers: no libpcl_* to load (see voxel_grid.cpp)
#include <pcl/filters/statistical_outlier_removal.h>

#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

namespace {

class StatisticalOutlier : public reglab::Filter {
 public:
  explicit StatisticalOutlier(const reglab::Params& p)
      : mean_k_(p.integer("mean_k")), stddev_mul_(p.real("stddev_mul")) {}

  reglab::Frame apply(const reglab::Frame& frame) const override {
    reglab::support::require_points(frame, 2, "statistical_outlier");
    auto input = reglab::remove_non_finite(*frame.cloud);
    pcl::StatisticalOutlierRemoval<reglab::Point> sor;
    sor.setInputCloud(input);
    sor.setMeanK(static_cast<int>(std::min<long long>(mean_k_, static_cast<long long>(input->size()) - 1)));
    sor.setStddevMulThresh(stddev_mul_);
    auto out = std::make_shared<reglab::Cloud>();
    sor.filter(*out);
    return reglab::support::with_filtered_cloud(frame, out);
  }

 private:
  // the parameters, read once
  long long mean_k_;
  double stddev_mul_;
};

}  // namespace

REGLAB_PLUGIN(StatisticalOutlier, "statistical_outlier", "1.0.0",
              "Removes sparse outliers by neighbour-distance statistics (PCL StatisticalOutlierRemoval)",
              {reglab::p_int("mean_k", 50, 1, 10000, "neighbours used for the mean distance (PCL tutorial: 50)"),
               reglab::p_double("stddev_mul", 1.0, 0.0, 100.0, "threshold in standard deviations above the mean")})
