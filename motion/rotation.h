#pragma once
// Rotation helpers: Euler angles in any BVH channel order, the 6D (forward, up) pair of
// Zhou et al., and its inverse by Gram–Schmidt.
#include <Eigen/Core>
#include <string>

namespace waymark {

// R = R_axis(order[0]) · R_axis(order[1]) · R_axis(order[2]), angles in degrees, applied
// intrinsically in the listed order (the BVH convention). `order` is e.g. "ZXY".
Eigen::Matrix3d euler_to_matrix(const std::string& order, const Eigen::Vector3d& degrees);
// The inverse for order "ZXY" (the writer's): returns (z, x, y) in degrees; stable at the
// poles (x = ±90°), where z absorbs the free angle and y = 0.
Eigen::Vector3d matrix_to_euler_zxy(const Eigen::Matrix3d& r);

// 6D: forward R·ẑ then up R·ŷ.
Eigen::Matrix<double, 6, 1> rotation_to_6d(const Eigen::Matrix3d& r);
// The nearest rotation to a (possibly unnormalized) 6D pair: up normalized, forward made
// orthogonal to it.
Eigen::Matrix3d rotation_from_6d(const Eigen::Matrix<double, 6, 1>& v);
// The same from the two 3-vectors (forward R·ẑ, up R·ŷ).
Eigen::Matrix3d rotation_from_forward_up(Eigen::Vector3d forward, Eigen::Vector3d up);

// Rotation of `deg` degrees about +y (a yaw: 0° faces +z, 90° faces +x).
Eigen::Matrix3d yaw_matrix(double deg);

}  // namespace waymark
