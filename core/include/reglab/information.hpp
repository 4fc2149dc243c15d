#pragma once
// The information matrix of point correspondences, in one place for the ICP
// loop (RefineResult::information) and the pose graph (information_from_clouds):
// Open3D's get_information_matrix_from_point_clouds convention, parameters
// (rx, ry, rz, tx, ty, tz) of a left perturbation in the target frame.
#include <Eigen/Core>

namespace reglab {

// Adds J^T J, J = [-[q]x | I], of one correspondence with target point q.
inline void add_point_information(Eigen::Matrix<double, 6, 6>& information, const Eigen::Vector3d& q) {
  Eigen::Matrix<double, 3, 6> J;
  J << 0, q.z(), -q.y(), 1, 0, 0,  //
      -q.z(), 0, q.x(), 0, 1, 0,   //
      q.y(), -q.x(), 0, 0, 0, 1;
  information.noalias() += J.transpose() * J;
}

// Adds J^T J, J = [q x g ; g], of one scalar constraint of a correspondence with
// target point q: a residual that changes by g . delta when q is displaced by
// delta (a point-to-plane row has g = n; coloured ICP's photometric row the
// weighted colour gradient). Rows e_x, e_y, e_z together are add_point_information.
inline void add_row_information(Eigen::Matrix<double, 6, 6>& information, const Eigen::Vector3d& q,
                                const Eigen::Vector3d& g) {
  Eigen::Matrix<double, 6, 1> j;
  j << q.cross(g), g;
  information.noalias() += j * j.transpose();
}

}  // namespace reglab
