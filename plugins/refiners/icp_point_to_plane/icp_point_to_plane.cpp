// Point-to-plane ICP (Chen & Medioni 1992; the linear least-squares estimation
// of Low 2004, as PCL IterativeClosestPointWithNormals): each iteration pairs
// every source point with its nearest target point and minimises the sum of
// squared distances to the target tangent planes.
//
// The loop, its parameters and its credibility checks are the one ICP loop of
// plugins/common (reglab/support/icp.hpp), shared with every ICP refiner.
#include "reglab/support/icp_refiner.hpp"

REGLAB_ICP_REFINER(reglab::support::PointToPlaneEstimator, "icp_point_to_plane", "2.0.0",
                   "Point-to-plane ICP, linearised least squares (Chen & Medioni 1992, Low 2004)")
