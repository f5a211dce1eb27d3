#pragma once
/// \file Where registration starts (the coarse stage of register_drive): the drive prior, for a
/// drive that as a whole lies off the reference (stage 2), and each fragment's initial pose
/// (stage 4): the prior where enough of the fragment lies near the reference, else the best of
/// the prior, identity and an ISS + FPFH + GROR search [3.3], chosen by a measured overlap so
/// that a wrong coarse pose never makes a fragment worse. Each with the record the report keeps.

#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/coarse/coarse.hpp"
#include "core/pipeline/register.hpp"
#include "core/reference/reference_index.hpp"

namespace sscreg::pipeline {

/// The drive prior (local frame): identity unless the drive's overlap with the reference is
/// below coarse.accept_overlap and the drive-wide coarse search places it better.
struct DrivePrior {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  bool moved = false;       ///< the prior is not identity
  nlohmann::json record;    ///< the report's summary.drive_coarse
};
/// `xyz`: the drive's working points (local frame, zero at `origin`).
DrivePrior drive_prior(const std::vector<Eigen::Vector3f>& xyz, const reference::ReferenceIndex& ref, const CoarseStageOptions& cs,
                       const Eigen::Vector3d& origin);

/// A fragment's initial pose and its record (the report's `coarse`); `failure`: why it has none
/// (the best candidate leaves an overlap below coarse.min_overlap), empty when it has one.
struct FragmentStart {
  Eigen::Matrix4d initial = Eigen::Matrix4d::Identity();
  nlohmann::json record;
  std::string failure;
};

/// The fragments' initial poses from one drive prior. The reference thinned for the coarse
/// search is made once, by the first fragment that needs it. Thread-safe.
class FragmentStarts {
 public:
  FragmentStarts(const reference::ReferenceIndex& ref, const CoarseStageOptions& cs, const DrivePrior& prior,
                 const Eigen::Vector3d& origin);
  /// `pts`: the fragment's points (local frame).
  FragmentStart operator()(const std::vector<Eigen::Vector3f>& pts) const;

 private:
  const reference::ReferenceIndex& ref_;
  const CoarseStageOptions& cs_;
  const DrivePrior& prior_;
  const Eigen::Vector3d origin_;
  const std::string prior_name_;  // "drive-prior" or "identity"
  mutable std::once_flag thin_once_;
  mutable coarse::Thinned thin_;
};

}  // namespace sscreg::pipeline
