#include "core/drift/correction.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

namespace sscreg::drift {

Eigen::Matrix4d interpolate(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b, double w) {
  const Eigen::Quaterniond qa(Eigen::Matrix3d(a.topLeftCorner<3, 3>())), qb(Eigen::Matrix3d(b.topLeftCorner<3, 3>()));
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = qa.slerp(w, qb).toRotationMatrix();
  T.topRightCorner<3, 1>() = (1 - w) * a.topRightCorner<3, 1>() + w * b.topRightCorner<3, 1>();
  return T;
}

const char* apply_mode_name(ApplyMode m) {
  switch (m) {
    case ApplyMode::kPiecewise: return "piecewise";
    case ApplyMode::kSmooth: return "smooth";
    case ApplyMode::kDrift: return "drift";
  }
  return "smooth";
}

std::optional<ApplyMode> apply_mode_from(const std::string& name) {
  for (ApplyMode m : {ApplyMode::kPiecewise, ApplyMode::kSmooth, ApplyMode::kDrift})
    if (name == apply_mode_name(m)) return m;
  return std::nullopt;
}

Correction::Correction(std::vector<double> begin, std::vector<double> end, const std::vector<Eigen::Matrix4d>& T_abs,
                       const Eigen::Vector3d& frame, ApplyMode mode, PoseInTime pose_in_time, double blend_s)
    : begin_(std::move(begin)),
      end_(std::move(end)),
      frame_(frame),
      mode_(mode == ApplyMode::kDrift && !pose_in_time ? ApplyMode::kSmooth : mode),
      pose_in_time_(std::move(pose_in_time)),
      blend_s_(blend_s) {
  for (std::size_t k = 0; k < T_abs.size(); ++k) {
    T_local_.push_back(cloud::absolute_to_local(T_abs[k], frame));
    centre_.push_back(0.5 * (begin_[k] + end_[k]));
  }
  if (mode_ == ApplyMode::kPiecewise) return;
  samples_.resize(T_local_.size());
  for (std::size_t k = 0; k < T_local_.size(); ++k) {
    const double span = std::max(0.0, end_[k] - begin_[k]);
    const auto n = static_cast<std::size_t>(std::ceil(span / kSampleStepS)) + 2;  // the last at or past end
    samples_[k].first = begin_[k];
    samples_[k].poses.reserve(n);
    for (std::size_t j = 0; j < n; ++j)
      samples_[k].poses.push_back(in_fragment(k, begin_[k] + static_cast<double>(j) * kSampleStepS).topRows<3>());
  }
}

std::size_t Correction::fragment_of(double t) const {
  const auto it = std::upper_bound(begin_.begin(), begin_.end(), t);
  return it == begin_.begin() ? 0 : static_cast<std::size_t>(it - begin_.begin() - 1);
}

Eigen::Matrix4d Correction::local_at(double t) const {
  if (T_local_.empty()) return Eigen::Matrix4d::Identity();
  return in_fragment(fragment_of(t), t);
}

Eigen::Matrix<double, 3, 4> Correction::point_transform(double t) const {
  if (samples_.empty()) return local_at(t).topRows<3>();
  const std::size_t k = fragment_of(t);
  const Samples& s = samples_[k];
  const double u = (t - s.first) / kSampleStepS;
  if (!(u >= 0.0) || u > static_cast<double>(s.poses.size() - 1)) return local_at(t).topRows<3>();  // outside the drive
  const auto i = std::min(static_cast<std::size_t>(u), s.poses.size() - 2);
  const double w = u - static_cast<double>(i);
  return (1.0 - w) * s.poses[i] + w * s.poses[i + 1];
}

Eigen::Matrix4d Correction::in_fragment(std::size_t k, double t) const {
  if (mode_ == ApplyMode::kPiecewise || (mode_ == ApplyMode::kSmooth && T_local_.size() == 1)) return T_local_[k];
  if (mode_ == ApplyMode::kDrift) {
    // Its own fragment's pose, and within blend_s of a join the mean of both sides' at the join
    // itself, ramping to its own at blend_s inside.
    const Eigen::Matrix4d own = pose_at(k, t);
    if (blend_s_ <= 0) return own;
    // Only where two fragments meet: across a hole between them (a recording gap) the drift
    // did not run on from one into the other.
    if (k > 0 && end_[k - 1] >= begin_[k] && t - begin_[k] < blend_s_)
      return interpolate(pose_at(k - 1, t), own, 0.5 + 0.5 * std::max(0.0, t - begin_[k]) / blend_s_);
    if (k + 1 < T_local_.size() && end_[k] >= begin_[k + 1] && end_[k] - t < blend_s_)
      return interpolate(own, pose_at(k + 1, t), 0.5 - 0.5 * std::max(0.0, end_[k] - t) / blend_s_);
    return own;
  }
  return smooth_at(t);
}

Eigen::Matrix4d Correction::pose_at(std::size_t k, double t) const {
  if (std::optional<Eigen::Matrix4d> p = pose_in_time_(k, t)) return *p;
  return smooth_at(t);
}

Eigen::Matrix4d Correction::smooth_at(double t) const {
  if (T_local_.size() == 1) return T_local_.front();
  if (t <= centre_.front()) return T_local_.front();
  if (t >= centre_.back()) return T_local_.back();
  const auto it = std::upper_bound(centre_.begin(), centre_.end(), t);
  const std::size_t b = static_cast<std::size_t>(it - centre_.begin()), a = b - 1;
  return interpolate(T_local_[a], T_local_[b], (t - centre_[a]) / (centre_[b] - centre_[a]));
}

void Correction::apply(cloud::Cloud& batch) const {
  const Eigen::Vector3d shift = batch.origin - frame_;  // batch local -> correction frame
  // Consecutive points share their time closely: reuse the transform while t repeats.
  double last_t = std::numeric_limits<double>::quiet_NaN();
  Eigen::Matrix<double, 3, 4> T = Eigen::Matrix<double, 3, 4>::Identity();
  for (std::size_t i = 0; i < batch.size(); ++i) {
    const double t = batch.gps_time[i];
    if (!(t == last_t)) {
      T = point_transform(t);
      last_t = t;
    }
    const Eigen::Vector3d p = batch.xyz[i].cast<double>() + shift;
    batch.xyz[i] = (T.leftCols<3>() * p + T.col(3) - shift).cast<float>();
  }
}

}  // namespace sscreg::drift
