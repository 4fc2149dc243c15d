// Point-to-point ICP (Besl & McKay 1992): each iteration pairs every source point
// with its nearest target point and moves the source by the rigid transform that
// minimises the sum of squared pair distances, in closed form (Horn 1987,
// Umeyama 1991: the SVD of the cross-covariance, as PCL's
// TransformationEstimationSVD).
//
// The loop, its parameters and its credibility checks are the one ICP loop of
// plugins/common (reglab/support/icp.hpp), shared with every ICP refiner; it
// replaced PCL's IterativeClosestPoint, whose per-point k-d tree queries made an
// iteration 10-20x slower than point-to-plane's and whose criteria meant
// something else under the same names.
#include "reglab/support/icp_refiner.hpp"

REGLAB_ICP_REFINER(reglab::support::PointToPointEstimator, "icp_point_to_point", "2.0.0",
                   "Point-to-point ICP, closed-form SVD estimate (Besl & McKay 1992, Umeyama 1991)")
