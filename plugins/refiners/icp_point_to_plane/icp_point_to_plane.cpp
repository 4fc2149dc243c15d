// Point-to-plane ICP (Chen & Medioni 1992; the linear least-squares estimation
// of Low 2004, as PCL IterativeClosestPointWithNormals): each iteration pairs
// every source point with its nearest target point and minimises the sum of
// squared distances to the target tangent planes.
//
// The loop, its parameters and its credibility checks are the one ICP loop of
// plugins/common (reglab/support/icp.hpp), shared with icp_point_to_point.
#include "reglab/plugin.hpp"
#include "reglab/support/icp.hpp"

namespace {

class IcpPointToPlane : public reglab::Refiner {
 public:
  explicit IcpPointToPlane(const reglab::Params& p) : p_(p), estimator_(reglab::support::point_to_plane_estimator()) {}

  reglab::RefineResult refine(const reglab::Frame& source, const reglab::Frame& target,
                              const Eigen::Isometry3d& T_init) const override {
    return reglab::support::run_icp(source, target, T_init, *estimator_,
                                    reglab::support::icp_options(p_, source, "icp_point_to_plane"),
                                    "icp_point_to_plane");
  }

 private:
  reglab::Params p_;
  std::unique_ptr<reglab::support::IcpEstimator> estimator_;
};

}  // namespace

REGLAB_PLUGIN(IcpPointToPlane, "icp_point_to_plane", "2.0.0",
              "Point-to-plane ICP, linearised least squares (Chen & Medioni 1992, Low 2004)",
              reglab::support::icp_param_table())
