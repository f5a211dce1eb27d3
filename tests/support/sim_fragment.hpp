#pragma once
/// \file A simulated fragment for registration tests: a stretch of a drive (static surfaces
/// only, at true and at recorded positions) and the reference around it, in one local frame.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace sscreg::test {

struct SimFragment {
  Eigen::Vector3d origin;                 ///< absolute position of the local frame's zero
  std::vector<Eigen::Vector3f> truth;     ///< fragment points at their true positions
  std::vector<Eigen::Vector3f> recorded;  ///< the same points as the drifting system recorded them
  std::vector<double> times;              ///< their GPS times
  std::vector<Eigen::Vector3f> target;    ///< reference (airborne + MLS) near the fragment
};

/// `seconds` of `preset`'s drive starting `t_from` seconds after its start.
SimFragment sim_fragment(const std::string& preset, unsigned seed, double t_from, double seconds);

}  // namespace sscreg::test
