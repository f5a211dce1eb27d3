#include "core/io/field_map.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace sscreg::io {

namespace {
std::string lower(std::string_view s) {
  std::string o(s);
  std::transform(o.begin(), o.end(), o.begin(), [](unsigned char c) { return std::tolower(c); });
  return o;
}
template <typename T>
T clamp_to(double v) {
  if (!std::isfinite(v)) return T{0};
  const double lo = static_cast<double>(std::numeric_limits<T>::min());
  const double hi = static_cast<double>(std::numeric_limits<T>::max());
  return static_cast<T>(std::clamp(std::round(v), lo, hi));
}
}  // namespace

Target target_for(std::string_view name) {
  const std::string n = lower(name);
  if (n == "x") return Target::kX;
  if (n == "y") return Target::kY;
  if (n == "z") return Target::kZ;
  if (n == "nx" || n == "normal_x") return Target::kNx;
  if (n == "ny" || n == "normal_y") return Target::kNy;
  if (n == "nz" || n == "normal_z") return Target::kNz;
  if (n == "intensity" || n == "i") return Target::kIntensity;
  if (n == "gps_time" || n == "gpstime" || n == "time" || n == "t" || n == "timestamp") return Target::kGpsTime;
  if (n == "red" || n == "r") return Target::kRed;
  if (n == "green" || n == "g") return Target::kGreen;
  if (n == "blue" || n == "b") return Target::kBlue;
  if (n == "nir" || n == "infrared") return Target::kNir;
  if (n == "classification" || n == "class") return Target::kClassification;
  if (n == "return_number") return Target::kReturnNumber;
  if (n == "number_of_returns") return Target::kNumberOfReturns;
  if (n == "point_source_id") return Target::kPointSourceId;
  if (n == "user_data") return Target::kUserData;
  if (n == "scan_angle") return Target::kScanAngle;
  if (n == "-" || n == "_" || n == "skip") return Target::kSkip;
  return Target::kScalar;
}

const char* column_name(Target t) {
  switch (t) {
    case Target::kX: return "x";
    case Target::kY: return "y";
    case Target::kZ: return "z";
    case Target::kNx: return "nx";
    case Target::kNy: return "ny";
    case Target::kNz: return "nz";
    case Target::kIntensity: return "intensity";
    case Target::kGpsTime: return "gps_time";
    case Target::kRed: return "red";
    case Target::kGreen: return "green";
    case Target::kBlue: return "blue";
    case Target::kNir: return "nir";
    case Target::kClassification: return "classification";
    case Target::kReturnNumber: return "return_number";
    case Target::kNumberOfReturns: return "number_of_returns";
    case Target::kPointSourceId: return "point_source_id";
    case Target::kUserData: return "user_data";
    case Target::kScanAngle: return "scan_angle";
    case Target::kSkip: return "-";
    case Target::kScalar: return "scalar";
  }
  return "?";
}

int scalar_index(const cloud::Cloud& c, const std::string& name) {
  for (std::size_t k = 0; k < c.scalar_names.size(); ++k)
    if (c.scalar_names[k] == name) return static_cast<int>(k);
  return -1;
}

FieldMap build_field_map(const std::vector<std::string>& names, const std::vector<bool>& float_columns) {
  using namespace cloud;
  FieldMap m;
  int seen_xyz = 0;
  for (std::size_t col = 0; col < names.size(); ++col) {
    const std::string& name = names[col];
    Target t = target_for(name);
    const bool is_float = col < float_columns.size() && float_columns[col];
    const bool integer_target = t == Target::kIntensity || t == Target::kRed || t == Target::kGreen || t == Target::kBlue ||
                                t == Target::kNir || t == Target::kClassification || t == Target::kReturnNumber ||
                                t == Target::kNumberOfReturns || t == Target::kPointSourceId || t == Target::kUserData;
    if (is_float && integer_target) t = Target::kScalar;
    // A name used twice keeps only its first column as the attribute.
    if (t != Target::kScalar && t != Target::kSkip && std::find(m.targets.begin(), m.targets.end(), t) != m.targets.end())
      t = Target::kScalar;
    m.targets.push_back(t);
    m.scalar_slot.push_back(-1);
    switch (t) {
      case Target::kX: case Target::kY: case Target::kZ: ++seen_xyz; break;
      case Target::kNx: case Target::kNy: case Target::kNz: m.attrs |= kNormal; break;
      case Target::kIntensity: m.attrs |= kIntensity; break;
      case Target::kGpsTime: m.attrs |= kGpsTime; break;
      case Target::kRed: case Target::kGreen: case Target::kBlue: m.attrs |= kRgb; break;
      case Target::kNir: m.attrs |= kNir; break;
      case Target::kClassification: m.attrs |= kClassification; break;
      case Target::kReturnNumber: case Target::kNumberOfReturns: m.attrs |= kReturns; break;
      case Target::kPointSourceId: m.attrs |= kPointSourceId; break;
      case Target::kUserData: m.attrs |= kUserData; break;
      case Target::kScanAngle: m.attrs |= kScanAngle; break;
      case Target::kScalar:
        m.scalar_slot.back() = static_cast<int>(m.scalar_names.size());
        m.scalar_names.push_back(name);
        m.attrs |= kScalars;
        break;
      case Target::kSkip: break;
    }
  }
  m.has_xyz = seen_xyz == 3;
  return m;
}

void set_value(cloud::Cloud& c, std::size_t i, const FieldMap& m, std::size_t col, double v, Eigen::Vector3d& abs) {
  switch (m.targets[col]) {
    case Target::kX: abs.x() = v; break;
    case Target::kY: abs.y() = v; break;
    case Target::kZ: abs.z() = v; break;
    case Target::kNx: c.normal[i].x() = static_cast<float>(v); break;
    case Target::kNy: c.normal[i].y() = static_cast<float>(v); break;
    case Target::kNz: c.normal[i].z() = static_cast<float>(v); break;
    case Target::kIntensity: c.intensity[i] = clamp_to<std::uint16_t>(v); break;
    case Target::kGpsTime: c.gps_time[i] = v; break;
    case Target::kRed: c.rgb[i][0] = clamp_to<std::uint16_t>(v); break;
    case Target::kGreen: c.rgb[i][1] = clamp_to<std::uint16_t>(v); break;
    case Target::kBlue: c.rgb[i][2] = clamp_to<std::uint16_t>(v); break;
    case Target::kNir: c.nir[i] = clamp_to<std::uint16_t>(v); break;
    case Target::kClassification: c.classification[i] = clamp_to<std::uint8_t>(v); break;
    case Target::kReturnNumber:
      c.returns[i] = cloud::pack_returns(clamp_to<std::uint8_t>(v), cloud::number_of_returns(c.returns[i]));
      break;
    case Target::kNumberOfReturns:
      c.returns[i] = cloud::pack_returns(cloud::return_number(c.returns[i]), clamp_to<std::uint8_t>(v));
      break;
    case Target::kPointSourceId: c.point_source_id[i] = clamp_to<std::uint16_t>(v); break;
    case Target::kUserData: c.user_data[i] = clamp_to<std::uint8_t>(v); break;
    case Target::kScanAngle: c.scan_angle_deg[i] = static_cast<float>(v); break;
    case Target::kScalar: c.scalars[static_cast<std::size_t>(m.scalar_slot[col])][i] = v; break;
    case Target::kSkip: break;
  }
}

std::vector<Target> columns_for(const cloud::Cloud& c) {
  using namespace cloud;
  std::vector<Target> t = {Target::kX, Target::kY, Target::kZ};
  auto add_if = [&](Attr a, std::initializer_list<Target> ts) {
    if (c.has(a)) t.insert(t.end(), ts);
  };
  add_if(kGpsTime, {Target::kGpsTime});
  add_if(kIntensity, {Target::kIntensity});
  add_if(kReturns, {Target::kReturnNumber, Target::kNumberOfReturns});
  add_if(kClassification, {Target::kClassification});
  add_if(kScanAngle, {Target::kScanAngle});
  add_if(kUserData, {Target::kUserData});
  add_if(kPointSourceId, {Target::kPointSourceId});
  add_if(kRgb, {Target::kRed, Target::kGreen, Target::kBlue});
  add_if(kNir, {Target::kNir});
  add_if(kNormal, {Target::kNx, Target::kNy, Target::kNz});
  return t;
}

double get_value(const cloud::Cloud& c, std::size_t i, Target t, std::size_t scalar_index) {
  switch (t) {
    case Target::kX: return c.origin.x() + static_cast<double>(c.xyz[i].x());
    case Target::kY: return c.origin.y() + static_cast<double>(c.xyz[i].y());
    case Target::kZ: return c.origin.z() + static_cast<double>(c.xyz[i].z());
    case Target::kNx: return c.normal[i].x();
    case Target::kNy: return c.normal[i].y();
    case Target::kNz: return c.normal[i].z();
    case Target::kIntensity: return c.intensity[i];
    case Target::kGpsTime: return c.gps_time[i];
    case Target::kRed: return c.rgb[i][0];
    case Target::kGreen: return c.rgb[i][1];
    case Target::kBlue: return c.rgb[i][2];
    case Target::kNir: return c.nir[i];
    case Target::kClassification: return c.classification[i];
    case Target::kReturnNumber: return cloud::return_number(c.returns[i]);
    case Target::kNumberOfReturns: return cloud::number_of_returns(c.returns[i]);
    case Target::kPointSourceId: return c.point_source_id[i];
    case Target::kUserData: return c.user_data[i];
    case Target::kScanAngle: return c.scan_angle_deg[i];
    case Target::kScalar: return c.scalars[scalar_index][i];
    case Target::kSkip: return 0.0;
  }
  return 0.0;
}

}  // namespace sscreg::io
