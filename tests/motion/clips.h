#pragma once
// Synthetic 22-joint motions for the motion tests: the default skeleton walking along a line,
// its root bobbing, every joint turning smoothly about its own random axis.
#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "motion/skeleton.h"

namespace waymark::test {

inline MotionClip turning_walk(int frames, unsigned seed, double amplitude) {
  MotionClip c;
  c.fps = 30;
  c.skeleton = default_adult_skeleton();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::array<Eigen::Vector3d, kJoints> axis{};
  for (auto& a : axis) a = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
  for (int f = 0; f < frames; ++f) {
    PoseFrame p;
    p.root = Eigen::Vector3d(0.3 + 0.02 * f, 0.92 + 0.01 * std::sin(0.3 * f), -1.0 + 0.04 * f);
    for (int j = 0; j < kJoints; ++j)
      p.local[static_cast<std::size_t>(j)] =
          Eigen::AngleAxisd(amplitude * std::sin(0.11 * f + j), axis[static_cast<std::size_t>(j)]).toRotationMatrix();
    c.frames.push_back(p);
  }
  return c;
}

}  // namespace waymark::test
