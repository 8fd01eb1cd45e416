#include "motion/rotation.h"

#include <Eigen/Geometry>
#include <cmath>

#include "core/error.h"

namespace waymark {

Eigen::Matrix3d euler_to_matrix(const std::string& order, const Eigen::Vector3d& degrees) {
  if (order.size() != 3) throw Error("euler_to_matrix: order must have three axes, got \"" + order + "\"");
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 3; ++i) {
    const double a = degrees[i] * M_PI / 180.0;
    Eigen::Vector3d axis;
    switch (order[static_cast<std::size_t>(i)]) {
      case 'X': axis = Eigen::Vector3d::UnitX(); break;
      case 'Y': axis = Eigen::Vector3d::UnitY(); break;
      case 'Z': axis = Eigen::Vector3d::UnitZ(); break;
      default: throw Error("euler_to_matrix: unknown axis in \"" + order + "\"");
    }
    r = r * Eigen::AngleAxisd(a, axis).toRotationMatrix();
  }
  return r;
}

Eigen::Vector3d matrix_to_euler_zxy(const Eigen::Matrix3d& r) {
  // R = Rz(z) Rx(x) Ry(y):  R(2,1) = sin x,  R(2,0) = -cos x sin y,  R(2,2) = cos x cos y,
  // R(0,1) = -sin z cos x,  R(1,1) = cos z cos x.
  const double sx = std::clamp(r(2, 1), -1.0, 1.0);
  double x = std::asin(sx), y, z;
  if (std::abs(sx) < 1.0 - 1e-12) {
    y = std::atan2(-r(2, 0), r(2, 2));
    z = std::atan2(-r(0, 1), r(1, 1));
  } else {
    // Gimbal lock: only z ± y is determined; put it all in z.
    y = 0;
    z = std::atan2(r(1, 0), r(0, 0));
  }
  const double k = 180.0 / M_PI;
  return {z * k, x * k, y * k};
}

Eigen::Matrix<double, 6, 1> rotation_to_6d(const Eigen::Matrix3d& r) {
  Eigen::Matrix<double, 6, 1> v;
  v << r.col(2), r.col(1);
  return v;
}

Eigen::Matrix3d rotation_from_6d(const Eigen::Matrix<double, 6, 1>& v) {
  return rotation_from_forward_up(v.head<3>(), v.tail<3>());
}

Eigen::Matrix3d rotation_from_forward_up(Eigen::Vector3d f, Eigen::Vector3d u) {
  if (u.norm() < 1e-12) u = Eigen::Vector3d::UnitY();
  u.normalize();
  f -= f.dot(u) * u;
  if (f.norm() < 1e-12) f = u.unitOrthogonal();
  f.normalize();
  Eigen::Matrix3d r;
  r.col(1) = u;
  r.col(2) = f;
  r.col(0) = u.cross(f);
  return r;
}

Eigen::Matrix3d yaw_matrix(double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

}  // namespace waymark
