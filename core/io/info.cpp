#include "core/io/info.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/io/byte_source.hpp"
#include "core/io/crs.hpp"
#include "core/io/trajectory.hpp"

namespace sscreg::io {

namespace {
nlohmann::json box_json(const cloud::Box& b) {
  if (b.empty()) return nullptr;
  return {{"min", {b.min.x(), b.min.y(), b.min.z()}}, {"max", {b.max.x(), b.max.y(), b.max.z()}}};
}
nlohmann::json vec_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
}  // namespace

namespace {
// A delivery's trajectory beside its clouds (an SBET of the platform's path): summarised as
// what --trajectory will read, when the file is no point cloud but is an SBET.
Result<nlohmann::json> sbet_info(const std::string& path) {
  SSCREG_ASSIGN_OR_RETURN(Trajectory t, read_sbet(path));
  constexpr double kDeg = M_PI / 180.0;
  double lat0 = 90, lat1 = -90, lon0 = 180, lon1 = -180, h0 = std::numeric_limits<double>::infinity(), h1 = -h0;
  for (const auto& p : t.poses) {
    lon0 = std::min(lon0, p.position.x() / kDeg);
    lon1 = std::max(lon1, p.position.x() / kDeg);
    lat0 = std::min(lat0, p.position.y() / kDeg);
    lat1 = std::max(lat1, p.position.y() / kDeg);
    h0 = std::min(h0, p.position.z());
    h1 = std::max(h1, p.position.z());
  }
  const bool increasing = std::is_sorted(t.poses.begin(), t.poses.end(), [](const Pose& a, const Pose& b) { return a.time_s < b.time_s; });
  nlohmann::json j = {{"file", path},
                      {"format", "SBET trajectory"},
                      {"poses", t.poses.size()},
                      {"gps_time", {{"min", t.poses.front().time_s}, {"max", t.poses.back().time_s}}},
                      {"latitude_deg", {lat0, lat1}},
                      {"longitude_deg", {lon0, lon1}},
                      {"ellipsoidal_height_m", {h0, h1}},
                      {"utm_zone", utm_zone(0.5 * (lon0 + lon1) * kDeg)},
                      {"note", "a trajectory, not a point cloud: give it to sscreg register --trajectory"}};
  if (!increasing) j["warning"] = "its GPS times do not increase record by record";
  return j;
}

}  // namespace

Result<nlohmann::json> file_info(const std::string& path, const ReadOptions& opts,
                                 const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
  auto opened = open_reader(path, opts);
  if (!opened.ok()) {
    // Not a point cloud: an SBET trajectory of the delivery is summarised as one.
    if (format_from_extension(path) == Format::kUnknown && starts_binary(path)) {
      auto sbet = sbet_info(path);
      if (sbet.ok()) return sbet;
      return invalid_argument("{} (nor an SBET trajectory: {})", opened.status().message(), sbet.status().message());
    }
    return opened.status();
  }
  auto reader = std::move(*opened);
  cloud::Cloud batch;
  cloud::Box bounds;
  std::uint64_t count = 0;
  double tmin = std::numeric_limits<double>::infinity(), tmax = -tmin;
  while (true) {
    SSCREG_ASSIGN_OR_RETURN(std::size_t n, reader->read(batch, opts.batch_points));
    if (n == 0) break;
    bounds.add(batch.bounds());
    count += n;
    if (progress) progress(count, reader->info().point_count.value_or(0));
    if (batch.has(cloud::kGpsTime))
      for (double t : batch.gps_time) {
        tmin = std::min(tmin, t);
        tmax = std::max(tmax, t);
      }
  }
  const CloudInfo& info = reader->info();
  if (info.las && !bounds.empty()) {
    // Float local coordinates carry ~1e-5 of noise at this distance: snap to the file's grid.
    const las::LasHeader& h = *info.las;
    for (int a = 0; a < 3; ++a) {
      bounds.min[a] = std::round((bounds.min[a] - h.offset[a]) / h.scale[a]) * h.scale[a] + h.offset[a];
      bounds.max[a] = std::round((bounds.max[a] - h.offset[a]) / h.scale[a]) * h.scale[a] + h.offset[a];
    }
  }
  nlohmann::json j;
  j["file"] = path;
  j["format"] = format_name(info.format);
  if (!info.format_detail.empty()) j["encoding"] = info.format_detail;
  j["points"] = count;
  j["bounds"] = box_json(bounds);
  j["attributes"] = cloud::attr_names(info.attrs);
  if (!info.scalar_names.empty()) j["scalar_fields"] = info.scalar_names;
  if (info.skipped_invalid) j["skipped_invalid_points"] = info.skipped_invalid;
  if (count > 0 && (info.attrs & cloud::kGpsTime)) j["gps_time"] = {{"min", tmin}, {"max", tmax}};
  if (info.scale) j["scale"] = vec_json(*info.scale);
  if (info.las) {
    const las::LasHeader& h = *info.las;
    j["version"] = fmt::format("{}.{}", h.version_major, h.version_minor);
    j["point_format"] = h.point_format;
    j["record_length"] = h.record_length;
    j["extra_bytes_per_point"] = h.extra_bytes();
    j["header_point_count"] = h.point_count;
    j["offset"] = vec_json(h.offset);
    j["system_id"] = h.system_id;
    j["generating_software"] = h.generating_software;
    j["global_encoding"] = h.global_encoding;
    j["gps_time_type"] = (h.global_encoding & 1) ? "adjusted_standard" : "week_seconds";
    j["header_bounds"] = box_json(h.bounds);
    // The header box is written from the quantised values: allow one scale step.
    bool match = !bounds.empty();
    nlohmann::json diff = nlohmann::json::array();
    for (int a = 0; a < 3 && !bounds.empty(); ++a) {
      const double tol = 1.5 * h.scale[a] + 1e-9 * std::abs(bounds.max[a]);
      const double dmin = h.bounds.min[a] - bounds.min[a], dmax = h.bounds.max[a] - bounds.max[a];
      diff.push_back({dmin, dmax});
      match = match && std::abs(dmin) <= tol && std::abs(dmax) <= tol;
    }
    if (count == 0) match = true;
    j["header_bounds_match"] = match;
    if (!match) j["header_bounds_difference"] = diff;
    nlohmann::json vlrs = nlohmann::json::array();
    for (const auto* list : {&h.vlrs, &h.evlrs})
      for (const auto& v : *list)
        vlrs.push_back({{"user_id", v.user_id}, {"record_id", v.record_id}, {"bytes", v.data.size()},
                        {"description", v.description}, {"extended", v.extended}});
    j["vlrs"] = vlrs;
    const std::string wkt = h.crs_wkt();
    j["crs_wkt"] = wkt.empty() ? nlohmann::json(nullptr) : nlohmann::json(wkt);
    const auto epsg = h.geotiff_epsg();
    if (epsg[0] || epsg[1] || epsg[2])
      j["geotiff_epsg"] = {{"projected", epsg[0]}, {"geographic", epsg[1]}, {"vertical", epsg[2]}};
    j["crs_units"] = las_crs_units(h).to_json();
    if (h.point_count != count) j["warning"] = fmt::format("header declares {} points, read {}", h.point_count, count);
  } else if (info.point_count && *info.point_count != count + info.skipped_invalid) {
    j["warning"] = fmt::format("header declares {} points, read {}", *info.point_count, count);
  }
  return j;
}

}  // namespace sscreg::io
