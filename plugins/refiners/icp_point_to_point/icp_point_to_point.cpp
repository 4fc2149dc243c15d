// Point-to-point ICP (Besl & McKay 1992): each iteration pairs every source point
// with its nearest target point and moves the source by the rigid transform that
// minimises the sum of squared pair distances, in closed form (Horn 1987,
// Umeyama 1991: the SVD of the cross-covariance, as PCL's
// TransformationEstimationSVD).
//
// The loop, its parameters and its credibility checks are the one ICP loop of
// plugins/common (reglab/support/icp.hpp), shared with icp_point_to_plane; it
// replaced PCL's IterativeClosestPoint, whose per-point k-d tree queries made an
// iteration 10-20x slower than point-to-plane's and whose criteria meant
// something else under the same names.
#include "reglab/plugin.hpp"
#include "reglab/support/icp.hpp"

namespace {

class IcpPointToPoint : public reglab::Refiner {
 public:
  explicit IcpPointToPoint(const reglab::Params& p) : p_(p), estimator_(reglab::support::point_to_point_estimator()) {}

  reglab::RefineResult refine(const reglab::Frame& source, const reglab::Frame& target,
                              const Eigen::Isometry3d& T_init) const override {
    return reglab::support::run_icp(source, target, T_init, *estimator_,
                                    reglab::support::icp_options(p_, source, "icp_point_to_point"),
                                    "icp_point_to_point");
  }

 private:
  reglab::Params p_;
  std::unique_ptr<reglab::support::IcpEstimator> estimator_;
};

}  // namespace

REGLAB_PLUGIN(IcpPointToPoint, "icp_point_to_point", "2.0.0",
              "Point-to-point ICP, closed-form SVD estimate (Besl & McKay 1992, Umeyama 1991)",
              reglab::support::icp_param_table())
