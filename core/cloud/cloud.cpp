#include "core/cloud/cloud.hpp"

#include <cmath>

namespace sscreg::cloud {

std::vector<std::string> attr_names(AttrSet set) {
  static const char* kNames[] = {"gps_time",     "intensity",  "returns",   "classification",
                                 "flags",        "scan_angle", "user_data", "point_source_id",
                                 "rgb",          "nir",        "wave_packet", "normal",
                                 "extra_bytes",  "scalars"};
  std::vector<std::string> out;
  for (unsigned b = 0; b < sizeof(kNames) / sizeof(kNames[0]); ++b)
    if (set & (1u << b)) out.emplace_back(kNames[b]);
  return out;
}

namespace {

template <typename Vec>
void size_array(Vec& v, bool present, std::size_t n) {
  if (present) {
    v.resize(n);
  } else {
    Vec().swap(v);
  }
}

// Calls f(array, attr) for every optional per-point array of one or more clouds
// (f(a.gps_time, b.gps_time, kGpsTime) for two); extra bytes are handled apart.
template <typename F, typename... Clouds>
void for_each_array(F&& f, Clouds&... c) {
  f(c.gps_time..., kGpsTime);
  f(c.intensity..., kIntensity);
  f(c.returns..., kReturns);
  f(c.classification..., kClassification);
  f(c.flags..., kFlags);
  f(c.scan_angle_deg..., kScanAngle);
  f(c.user_data..., kUserData);
  f(c.point_source_id..., kPointSourceId);
  f(c.rgb..., kRgb);
  f(c.nir..., kNir);
  f(c.wave_packet..., kWavePacket);
  f(c.normal..., kNormal);
}

}  // namespace

void Cloud::resize(std::size_t n, AttrSet set) {
  attrs = set;
  xyz.resize(n, Eigen::Vector3f::Zero());
  for_each_array([&](auto& v, Attr a) { size_array(v, (set & a) != 0, n); }, *this);
  if (set & kExtraBytes) {
    extra_bytes.resize(n * extra_bytes_per_point);
  } else {
    std::vector<std::uint8_t>().swap(extra_bytes);
    extra_bytes_per_point = 0;
  }
  if (set & kScalars) {
    scalars.resize(scalar_names.size());
    for (auto& s : scalars) s.resize(n);
  } else {
    scalar_names.clear();
    scalars.clear();
  }
}

void Cloud::reserve(std::size_t n) {
  xyz.reserve(n);
  for_each_array(
      [&](auto& v, Attr a) {
        if (has(a)) v.reserve(n);
      },
      *this);
  if (has(kExtraBytes)) extra_bytes.reserve(n * extra_bytes_per_point);
  for (auto& s : scalars) s.reserve(n);
}

void Cloud::push_back_from(const Cloud& other, std::size_t i) {
  const Eigen::Vector3d shift = other.origin - origin;
  xyz.push_back((other.xyz[i].cast<double>() + shift).cast<float>());
  for_each_array(
      [&](auto& v, const auto& ov, Attr a) {
        if (has(a)) v.push_back(ov[i]);
      },
      *this, other);
  if (has(kExtraBytes)) {
    const auto* src = other.extra_bytes.data() + i * other.extra_bytes_per_point;
    extra_bytes.insert(extra_bytes.end(), src, src + extra_bytes_per_point);
  }
  for (std::size_t k = 0; k < scalars.size() && k < other.scalars.size(); ++k)
    scalars[k].push_back(other.scalars[k][i]);
}

void Cloud::append(const Cloud& other) {
  const bool same_layout = other.attrs == attrs && other.extra_bytes_per_point == extra_bytes_per_point &&
                           other.scalars.size() == scalars.size();
  if (!same_layout || other.origin != origin) {
    reserve(size() + other.size());
    for (std::size_t i = 0; i < other.size(); ++i) push_back_from(other, i);
    return;
  }
  auto concat = [](auto& v, const auto& ov) { v.insert(v.end(), ov.begin(), ov.end()); };
  concat(xyz, other.xyz);
  for_each_array(
      [&](auto& v, const auto& ov, Attr a) {
        if (has(a)) concat(v, ov);
      },
      *this, other);
  concat(extra_bytes, other.extra_bytes);
  for (std::size_t k = 0; k < scalars.size(); ++k) concat(scalars[k], other.scalars[k]);
}

Box Cloud::bounds() const {
  Box local;
  if (xyz.empty()) return local;
  Eigen::Vector3f lo = xyz[0], hi = xyz[0];
  for (const auto& p : xyz) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  local.min = origin + lo.cast<double>();
  local.max = origin + hi.cast<double>();
  return local;
}

void Cloud::rebase(const Eigen::Vector3d& new_origin) {
  const Eigen::Vector3d shift = origin - new_origin;
  for (auto& p : xyz) p = (p.cast<double>() + shift).cast<float>();
  origin = new_origin;
}

bool Cloud::consistent() const {
  bool ok = true;
  for_each_array([&](const auto& v, Attr a) { ok = ok && (has(a) ? v.size() == size() : v.empty()); },
                 *this);
  if (has(kExtraBytes))
    ok = ok && extra_bytes.size() == size() * static_cast<std::size_t>(extra_bytes_per_point);
  if (has(kScalars)) {
    ok = ok && scalars.size() == scalar_names.size();
    for (const auto& s : scalars) ok = ok && s.size() == size();
  }
  return ok;
}

Eigen::Vector3d origin_for(const Box& bounds) {
  if (bounds.empty()) return Eigen::Vector3d::Zero();
  return origin_for(bounds.center());
}

Eigen::Vector3d origin_for(const Eigen::Vector3d& point) { return {std::round(point.x()), std::round(point.y()), std::round(point.z())}; }

void transform_cloud(Cloud& cloud, const Transform& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d moved = R * cloud.origin + T.topRightCorner<3, 1>();
  const Eigen::Vector3d new_origin(std::round(moved.x()), std::round(moved.y()),
                                   std::round(moved.z()));
  // p' - o' = R * local + (R * o + t - o'), all in double.
  const Eigen::Vector3d shift = moved - new_origin;
  for (auto& p : cloud.xyz) p = (R * p.cast<double>() + shift).cast<float>();
  if (cloud.has(kNormal)) {
    const Eigen::Matrix3f Rf = R.cast<float>();
    for (auto& n : cloud.normal) n = Rf * n;
  }
  cloud.origin = new_origin;
}

std::vector<Eigen::Vector3f> placed_by(const Transform& T, const std::vector<Eigen::Vector3f>& pts) {
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
  std::vector<Eigen::Vector3f> out(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) out[i] = R * pts[i] + t;
  return out;
}

Transform local_to_absolute(const Transform& T, const Eigen::Vector3d& o) {
  Transform A = T;
  A.topRightCorner<3, 1>() = T.topRightCorner<3, 1>() + o - T.topLeftCorner<3, 3>() * o;
  return A;
}

Transform absolute_to_local(const Transform& T, const Eigen::Vector3d& o) {
  Transform L = T;
  L.topRightCorner<3, 1>() = T.topLeftCorner<3, 3>() * o + T.topRightCorner<3, 1>() - o;
  return L;
}

std::array<double, 16> to_row_major(const Transform& T) {
  std::array<double, 16> m{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[static_cast<std::size_t>(r * 4 + c)] = T(r, c);
  return m;
}

Transform from_row_major(const std::array<double, 16>& m) {
  Transform T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = m[static_cast<std::size_t>(r * 4 + c)];
  return T;
}

}  // namespace sscreg::cloud
