#include "core/io/trajectory.hpp"

#include <algorithm>
#include <cmath>

#include "core/io/atomic_file.hpp"
#include "core/io/byte_source.hpp"
#include "core/io/line_reader.hpp"
#include "core/io/numbers.hpp"

namespace sscreg::io {

namespace {
constexpr double kDeg = M_PI / 180.0;
constexpr std::size_t kSbetRecord = 17 * 8;
}  // namespace

Eigen::Vector3d Trajectory::position_at(double t) const {
  if (poses.empty()) return Eigen::Vector3d::Zero();
  if (t <= poses.front().time_s) return poses.front().position;
  if (t >= poses.back().time_s) return poses.back().position;
  const auto it = std::upper_bound(poses.begin(), poses.end(), t, [](double v, const Pose& p) { return v < p.time_s; });
  const Pose& b = *it;
  const Pose& a = *(it - 1);
  const double dt = b.time_s - a.time_s;
  const double w = dt > 0 ? (t - a.time_s) / dt : 0.0;
  return a.position + w * (b.position - a.position);
}

Result<Trajectory> read_trajectory_csv(const std::string& path) {
  SSCREG_ASSIGN_OR_RETURN(auto src, open_file_source(path));
  if (src->size() == 0) return invalid_argument("{}: empty trajectory file, expected time,x,y,z lines", path);
  LineReader lines(*src, 0);
  std::string_view line;
  Trajectory traj;
  std::size_t ncols = 0;
  while (true) {
    SSCREG_ASSIGN_OR_RETURN(bool more, lines.next(line));
    if (!more) break;
    if (line.empty() || line[0] == '#') continue;
    const char d = line.find(',') != std::string_view::npos ? ',' : ' ';
    std::vector<double> v;
    bool words = false, finite = true;
    std::string_view bad_token;
    split_fields(line, d, [&](std::string_view t) {
      double x = 0;
      const bool number = parse_double(t, x);
      if ((!number || !std::isfinite(x)) && bad_token.empty()) bad_token = t;
      words = words || !number;
      finite = finite && number && std::isfinite(x);
      v.push_back(x);
    });
    if (words && traj.poses.empty() && ncols == 0) {  // a header line naming the columns
      ncols = v.size();
      continue;
    }
    if (!finite)
      return invalid_argument("{}: line {}: '{}' is not a finite number", path, lines.line_number(), bad_token);
    if (v.size() != 4 && v.size() != 7)
      return invalid_argument("{}: line {}: expected 4 (time,x,y,z) or 7 (…,roll,pitch,yaw) values, found {}", path,
                              lines.line_number(), v.size());
    Pose p;
    p.time_s = v[0];
    p.position = {v[1], v[2], v[3]};
    if (v.size() == 7) {
      p.rpy = Eigen::Vector3d(v[4], v[5], v[6]) * kDeg;
      traj.has_attitude = true;
    }
    if (!traj.poses.empty() && p.time_s <= traj.poses.back().time_s)
      return invalid_argument("{}: line {}: time {} does not increase (previous {})", path, lines.line_number(), p.time_s,
                              traj.poses.back().time_s);
    traj.poses.push_back(p);
  }
  if (traj.poses.empty()) return invalid_argument("{}: no trajectory records", path);
  return traj;
}

Status write_trajectory_csv(const std::string& path, const Trajectory& t) {
  SSCREG_ASSIGN_OR_RETURN(AtomicFile f, AtomicFile::create(path));
  std::string text = "time,x,y,z,roll,pitch,yaw\n";
  for (const auto& p : t.poses) {
    fmt::format_to(std::back_inserter(text), "{:.6f},{:.4f},{:.4f},{:.4f},{:.6f},{:.6f},{:.6f}\n", p.time_s,
                   p.position.x(), p.position.y(), p.position.z(), p.rpy.x() / kDeg, p.rpy.y() / kDeg, p.rpy.z() / kDeg);
  }
  SSCREG_TRY(f.write(text));
  return f.commit();
}

Result<Trajectory> read_sbet(const std::string& path) {
  SSCREG_ASSIGN_OR_RETURN(auto src, open_file_source(path));
  const std::uint64_t size = src->size();
  if (size == 0) return invalid_argument("{}: empty SBET file", path);
  if (size % kSbetRecord != 0)
    return invalid_argument("{}: SBET size {} is not a multiple of the {}-byte record (17 doubles); truncated at byte {}",
                            path, size, kSbetRecord, size - size % kSbetRecord);
  Trajectory traj;
  traj.geographic = true;
  traj.has_attitude = true;
  std::vector<std::byte> buf(static_cast<std::size_t>(size));
  SSCREG_TRY(src->read_exact(0, buf, "SBET records"));
  for (std::uint64_t r = 0; r < size / kSbetRecord; ++r) {
    const std::byte* p = buf.data() + r * kSbetRecord;
    double v[17];
    for (int k = 0; k < 17; ++k) v[k] = load_le<double>(p + 8 * k);
    for (int k = 0; k < 17; ++k)
      if (!std::isfinite(v[k])) return invalid_argument("{}: record {} (byte offset {}): value {} is not finite", path, r, r * kSbetRecord + 8 * k, k);
    if (std::abs(v[1]) > M_PI / 2 || std::abs(v[2]) > 2 * M_PI)
      return invalid_argument("{}: record {} (byte offset {}): latitude/longitude {} {} are not radians", path, r,
                              r * kSbetRecord, v[1], v[2]);
    Pose pose;
    pose.time_s = v[0];
    pose.position = {v[2], v[1], v[3]};
    pose.rpy = {v[7], v[8], v[9] - v[10]};  // heading = platform heading - wander angle
    traj.poses.push_back(pose);
  }
  return traj;
}

bool starts_binary(const std::string& path) {
  auto src = open_file_source(path);
  if (!src.ok()) return false;
  std::byte head[256];
  auto n = (*src)->read_at(0, head);
  if (!n.ok()) return false;
  for (std::size_t i = 0; i < *n; ++i) {
    const auto c = static_cast<unsigned char>(head[i]);
    if (c == 0 || (c < 32 && c != '\n' && c != '\r' && c != '\t')) return true;
  }
  return false;
}

Result<Trajectory> read_trajectory(const std::string& path) {
  SSCREG_ASSIGN_OR_RETURN(auto src, open_file_source(path));  // a file that cannot be opened is named so
  return starts_binary(path) ? read_sbet(path) : read_trajectory_csv(path);
}

int utm_zone(double lon_rad) {
  const double lon = lon_rad / kDeg;
  return std::clamp(static_cast<int>(std::floor((lon + 180.0) / 6.0)) + 1, 1, 60);
}

Eigen::Vector2d utm_forward(double lat, double lon, int zone) {
  // Transverse Mercator after Snyder (1987), "Map Projections: A Working Manual", eq. 8-9..8-10.
  if (zone <= 0) zone = utm_zone(lon);
  constexpr double a = 6378137.0, f = 1.0 / 298.257223563, k0 = 0.9996;
  const double e2 = f * (2 - f), ep2 = e2 / (1 - e2);
  const double lon0 = ((zone - 1) * 6 - 180 + 3) * kDeg;
  const double N = a / std::sqrt(1 - e2 * std::sin(lat) * std::sin(lat));
  const double T = std::tan(lat) * std::tan(lat);
  const double C = ep2 * std::cos(lat) * std::cos(lat);
  const double A = std::cos(lat) * (lon - lon0);
  const double e4 = e2 * e2, e6 = e4 * e2;
  const double M = a * ((1 - e2 / 4 - 3 * e4 / 64 - 5 * e6 / 256) * lat - (3 * e2 / 8 + 3 * e4 / 32 + 45 * e6 / 1024) * std::sin(2 * lat) +
                        (15 * e4 / 256 + 45 * e6 / 1024) * std::sin(4 * lat) - (35 * e6 / 3072) * std::sin(6 * lat));
  const double x = k0 * N * (A + (1 - T + C) * A * A * A / 6 + (5 - 18 * T + T * T + 72 * C - 58 * ep2) * std::pow(A, 5) / 120);
  double y = k0 * (M + N * std::tan(lat) * (A * A / 2 + (5 - T + 9 * C + 4 * C * C) * std::pow(A, 4) / 24 +
                                          (61 - 58 * T + T * T + 600 * C - 330 * ep2) * std::pow(A, 6) / 720));
  if (lat < 0) y += 1e7;
  return {x + 500000.0, y};
}

void project_to_utm(Trajectory& t, int zone) {
  if (!t.geographic) return;
  if (zone <= 0 && !t.poses.empty()) zone = utm_zone(t.poses.front().position.x());
  for (auto& p : t.poses) {
    const Eigen::Vector2d en = utm_forward(p.position.y(), p.position.x(), zone);
    p.position = {en.x(), en.y(), p.position.z()};
  }
  t.geographic = false;
}

}  // namespace sscreg::io
