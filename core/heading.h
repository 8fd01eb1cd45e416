#pragma once
// The one heading convention of Waymark: a yaw about +y in degrees, 0° faces +z and 90°
// faces +x, so the floor direction (x, z) of a yaw a is (sin a, cos a). Scene files,
// anchors, the planner and the motion representation all use these two functions.
#include <Eigen/Core>
#include <cmath>

namespace waymark {

// Unit floor direction (x, z) of a yaw in degrees.
inline Eigen::Vector2d facing_vector(double facing_deg) {
  const double a = facing_deg * M_PI / 180.0;
  return {std::sin(a), std::cos(a)};
}

// The yaw in [0, 360) of a floor direction (x, z) (need not be unit).
inline double facing_deg_of(const Eigen::Vector2d& dir) {
  double d = std::atan2(dir.x(), dir.y()) * 180.0 / M_PI;
  if (d < 0) d += 360.0;
  // A direction a rounding error left of +z gives -1e-15 + 360 = 360 exactly: that is 0.
  return d >= 360.0 ? 0.0 : d;
}

}  // namespace waymark
