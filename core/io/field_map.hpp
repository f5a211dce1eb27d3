#pragma once
/// \file Mapping of named columns (PLY properties, PCD fields, text columns) onto Cloud
/// attributes; what maps nowhere becomes a named scalar.

#include <string>
#include <string_view>
#include <vector>

#include "core/cloud/cloud.hpp"

namespace sscreg::io {

enum class Target {
  kX, kY, kZ, kNx, kNy, kNz, kIntensity, kGpsTime, kRed, kGreen, kBlue, kNir, kClassification,
  kReturnNumber, kNumberOfReturns, kPointSourceId, kUserData, kScanAngle, kSkip, kScalar
};

/// The target of a column name (case-insensitive; "-", "_" and "skip" are kSkip).
Target target_for(std::string_view name);
/// The canonical column name we write for a target ("x", "gps_time", "red", ...).
const char* column_name(Target t);

/// Column -> target plan for a list of column names.
struct FieldMap {
  std::vector<Target> targets;
  std::vector<int> scalar_slot;   ///< index into Cloud::scalars for kScalar columns, else -1
  std::vector<std::string> scalar_names;
  cloud::AttrSet attrs = cloud::kNone;
  bool has_xyz = false;           ///< x, y and z all present
};
/// `float_columns` (PLY/PCD) marks floating-point columns: those keep their exact values as
/// named scalars even when their name is an integer attribute (a float "intensity").
FieldMap build_field_map(const std::vector<std::string>& names, const std::vector<bool>& float_columns = {});

/// Index of the scalar column named `name` in `c`, or -1.
int scalar_index(const cloud::Cloud& c, const std::string& name);

/// Stores one column value of point i; xyz go to `abs` (absolute, set by the caller).
/// Colours are 16-bit values here (callers scale 8-bit sources by 257).
void set_value(cloud::Cloud& c, std::size_t i, const FieldMap& m, std::size_t column, double v, Eigen::Vector3d& abs);

/// Columns we write for a cloud, in order (x, y, z first), and the value of a column.
std::vector<Target> columns_for(const cloud::Cloud& c);
double get_value(const cloud::Cloud& c, std::size_t i, Target t, std::size_t scalar_index = 0);

}  // namespace sscreg::io
