#include "core/fine/poles.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Dense>
#include <tbb/parallel_sort.h>

namespace sscreg::fine {

namespace {

// A cell of the horizontal slices: (slice, x, y) in 21 bits each, offset so negatives fit; the
// slice in the high bits keeps each slice's cells together.
std::uint64_t key_of(std::int64_t slice, std::int64_t x, std::int64_t y) {
  constexpr std::int64_t kOff = 1 << 20;
  return (static_cast<std::uint64_t>(slice + kOff) << 42) | (static_cast<std::uint64_t>(x + kOff) << 21) |
         static_cast<std::uint64_t>(y + kOff);
}
constexpr std::uint32_t kTarget = 0x80000000u;  // a target point's index in Entry::idx

struct Entry {
  std::uint64_t key;
  std::uint32_t idx;  // source index, or target index | kTarget
};

// A small isolated cluster of one slice: the cells it covers, its centre and its points.
struct Blob {
  int slice = 0;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  std::vector<std::uint32_t> cells;  // indices into the cell table
};

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// The algebraic circle through the points (x^2 + y^2 + D x + E y + F = 0 by least squares):
// biased on a short arc, but on the arc's concave side, where the geometric fit starts.
Eigen::Vector2d kasa_centre(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (const auto& p : pts) m += p;
  m /= static_cast<double>(pts.size());
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector2d d = p - m;
    const Eigen::Vector3d row(d.x(), d.y(), 1.0);
    A.noalias() += row * row.transpose();
    b += row * -(d.squaredNorm());
  }
  const Eigen::Vector3d x = A.ldlt().solve(b);
  return x.allFinite() ? Eigen::Vector2d(m - 0.5 * x.head<2>()) : m;
}

// Circle of a shared radius r with centre a for the source points and b for the target points:
// min sum (|p - a| - r)^2 + sum (|q - b| - r)^2 by Gauss-Newton from each cloud's algebraic circle.
bool fit_pair(const std::vector<Eigen::Vector2d>& s, const std::vector<Eigen::Vector2d>& t, Pole& pole) {
  Eigen::Vector2d a = kasa_centre(s), b = kasa_centre(t);
  double r = 0.0;
  for (const auto& p : s) r += (p - a).norm();
  for (const auto& q : t) r += (q - b).norm();
  r /= static_cast<double>(s.size() + t.size());
  for (int it = 0; it < 50; ++it) {
    Eigen::Matrix<double, 5, 5> H = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    auto add = [&](const std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& c, int off) {
      for (const auto& p : pts) {
        const Eigen::Vector2d d = p - c;
        const double n = d.norm();
        if (n < 1e-9) continue;
        Eigen::Matrix<double, 5, 1> J = Eigen::Matrix<double, 5, 1>::Zero();
        J.segment<2>(off) = -d / n;
        J(4) = -1.0;
        const double e = n - r;
        H.noalias() += J * J.transpose();
        g.noalias() += J * e;
      }
    };
    add(s, a, 0);
    add(t, b, 2);
    const Eigen::Matrix<double, 5, 1> step = H.ldlt().solve(-g);
    if (!step.allFinite()) return false;
    a += step.segment<2>(0);
    b += step.segment<2>(2);
    r += step(4);
    if (step.norm() < 1e-8) break;
  }
  double sum = 0.0;
  for (const auto& p : s) sum += std::pow((p - a).norm() - r, 2);
  for (const auto& q : t) sum += std::pow((q - b).norm() - r, 2);
  pole.source_centre = a;
  pole.target_centre = b;
  pole.radius = r;
  pole.rms_m = std::sqrt(sum / static_cast<double>(s.size() + t.size()));
  return true;
}

}  // namespace

std::vector<Pole> find_poles(const std::vector<Eigen::Vector3f>& source, const std::vector<Eigen::Vector3f>& source_normals,
                             const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& target_normals,
                             const PoleOptions& opts, const std::vector<double>* source_times) {
  std::vector<Pole> poles;
  const double inv_cell = 1.0 / opts.cell_m, inv_slice = 1.0 / opts.slice_m;
  // The points that can lie on an upright: not facing up or down (ground, roofs); unknown
  // normals kept. A pole's own normals may point anywhere round it (on a thin arc they all
  // follow the line of sight), so they only exclude, they do not find.
  std::vector<Entry> entries;
  entries.reserve(source.size() + target.size());
  auto add = [&](const std::vector<Eigen::Vector3f>& pts, const std::vector<Eigen::Vector3f>& normals, std::uint32_t tag) {
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (std::abs(normals[i].z()) > opts.max_normal_z) continue;
      const Eigen::Vector3f& p = pts[i];
      entries.push_back({key_of(static_cast<std::int64_t>(std::floor(p.z() * inv_slice)), static_cast<std::int64_t>(std::floor(p.x() * inv_cell)),
                                static_cast<std::int64_t>(std::floor(p.y() * inv_cell))),
                         static_cast<std::uint32_t>(i) | tag});
    }
  };
  add(source, source_normals, 0);
  // The target only where the source is (1 m columns and their neighbours): a pole needs both.
  auto column_of = [](const Eigen::Vector3f& p) {
    return std::pair<std::int64_t, std::int64_t>(static_cast<std::int64_t>(std::floor(p.x())), static_cast<std::int64_t>(std::floor(p.y())));
  };
  std::vector<std::pair<std::int64_t, std::int64_t>> source_columns;
  for (const Entry& e : entries) source_columns.push_back(column_of(source[e.idx]));
  std::sort(source_columns.begin(), source_columns.end());
  source_columns.erase(std::unique(source_columns.begin(), source_columns.end()), source_columns.end());
  std::unordered_set<std::uint64_t> columns_seen;
  for (const auto& [x, y] : source_columns)
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) columns_seen.insert(key_of(0, x + dx, y + dy));
  const std::size_t n_source = entries.size();
  add(target, target_normals, kTarget);
  entries.erase(std::remove_if(entries.begin() + static_cast<std::ptrdiff_t>(n_source), entries.end(),
                               [&](const Entry& e) {
                                 const auto [x, y] = column_of(target[e.idx & ~kTarget]);
                                 return !columns_seen.count(key_of(0, x, y));
                               }),
                entries.end());
  tbb::parallel_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return a.key < b.key || (a.key == b.key && a.idx < b.idx); });
  // The occupied cells: key and range of entries.
  std::vector<std::uint64_t> cell_key;
  std::vector<std::uint32_t> cell_begin;
  for (std::size_t i = 0; i < entries.size(); ++i)
    if (i == 0 || entries[i].key != entries[i - 1].key) {
      cell_key.push_back(entries[i].key);
      cell_begin.push_back(static_cast<std::uint32_t>(i));
    }
  cell_begin.push_back(static_cast<std::uint32_t>(entries.size()));
  std::unordered_map<std::uint64_t, std::uint32_t> cell_of;
  cell_of.reserve(cell_key.size());
  for (std::size_t c = 0; c < cell_key.size(); ++c) cell_of.emplace(cell_key[c], static_cast<std::uint32_t>(c));
  constexpr std::int64_t kOff = 1 << 20, kMask = (1 << 21) - 1;
  auto slice_of = [&](std::uint64_t k) { return static_cast<std::int64_t>(k >> 42) - kOff; };
  auto x_of = [&](std::uint64_t k) { return static_cast<std::int64_t>((k >> 21) & kMask) - kOff; };
  auto y_of = [&](std::uint64_t k) { return static_cast<std::int64_t>(k & kMask) - kOff; };
  // Per slice, the clusters of cells touching each other (8-neighbours); a blob is one no wider
  // than the footprint with nothing else within the clearance round it.
  const int max_cells = static_cast<int>(std::ceil(opts.max_footprint_m * inv_cell));
  const int clear = static_cast<int>(std::ceil(opts.clearance_m * inv_cell));
  std::vector<std::int32_t> cluster(cell_key.size(), -1);
  std::vector<Blob> blobs;
  std::vector<std::uint32_t> stack, members;
  for (std::size_t c0 = 0; c0 < cell_key.size(); ++c0) {
    if (cluster[c0] >= 0) continue;
    const auto id = static_cast<std::int32_t>(c0);
    members.clear();
    stack.assign(1, static_cast<std::uint32_t>(c0));
    cluster[c0] = id;
    std::int64_t lx = x_of(cell_key[c0]), hx = lx, ly = y_of(cell_key[c0]), hy = ly;
    const std::int64_t sl = slice_of(cell_key[c0]);
    bool wide = false;
    while (!stack.empty()) {
      const std::uint32_t c = stack.back();
      stack.pop_back();
      members.push_back(c);
      const std::int64_t x = x_of(cell_key[c]), y = y_of(cell_key[c]);
      lx = std::min(lx, x), hx = std::max(hx, x), ly = std::min(ly, y), hy = std::max(hy, y);
      if (hx - lx >= max_cells || hy - ly >= max_cells) wide = true;  // keep flooding: its cells are taken
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
          const auto it = cell_of.find(key_of(sl, x + dx, y + dy));
          if (it == cell_of.end() || cluster[it->second] >= 0) continue;
          cluster[it->second] = id;
          stack.push_back(it->second);
        }
    }
    if (wide) continue;
    std::size_t n_points = 0;
    for (auto c : members) n_points += cell_begin[c + 1] - cell_begin[c];
    if (n_points < opts.min_slice_points) continue;
    bool crowded = false;
    for (std::int64_t x = lx - clear; x <= hx + clear && !crowded; ++x)
      for (std::int64_t y = ly - clear; y <= hy + clear; ++y) {
        const auto it = cell_of.find(key_of(sl, x, y));
        if (it != cell_of.end() && cluster[it->second] != id) {
          crowded = true;
          break;
        }
      }
    if (crowded) continue;
    Blob b;
    b.slice = static_cast<int>(sl);
    b.centre = Eigen::Vector2d(0.5 * static_cast<double>(lx + hx + 1), 0.5 * static_cast<double>(ly + hy + 1)) * opts.cell_m;
    b.cells = members;
    blobs.push_back(std::move(b));
  }
  // Blobs stacked slice on slice (centres within the footprint) make a column.
  std::map<std::pair<int, std::int64_t>, std::vector<std::uint32_t>> by_slice;  // (slice, coarse x) -> blobs
  auto coarse_x = [&](double x) { return static_cast<std::int64_t>(std::floor(x / opts.max_footprint_m)); };
  for (std::size_t i = 0; i < blobs.size(); ++i) by_slice[{blobs[i].slice, coarse_x(blobs[i].centre.x())}].push_back(static_cast<std::uint32_t>(i));
  std::vector<std::uint32_t> parent(blobs.size());
  for (std::size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<std::uint32_t>(i);
  auto root = [&](std::uint32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (std::size_t i = 0; i < blobs.size(); ++i) {
    const std::int64_t cx = coarse_x(blobs[i].centre.x());
    for (std::int64_t gx = cx - 1; gx <= cx + 1; ++gx) {
      const auto it = by_slice.find({blobs[i].slice + 1, gx});
      if (it == by_slice.end()) continue;
      for (auto j : it->second)
        if ((blobs[j].centre - blobs[i].centre).norm() <= opts.max_footprint_m) parent[root(static_cast<std::uint32_t>(i))] = root(j);
    }
  }
  std::map<std::uint32_t, std::vector<std::uint32_t>> columns;
  for (std::size_t i = 0; i < blobs.size(); ++i) columns[root(static_cast<std::uint32_t>(i))].push_back(static_cast<std::uint32_t>(i));
  for (const auto& [r, members_of] : columns) {
    if (members_of.size() < 2) continue;
    std::vector<Eigen::Vector2d> s, t;
    double time_sum = 0.0;
    float z_lo = 1e30f, z_hi = -1e30f;
    for (auto b : members_of)
      for (auto c : blobs[b].cells)
        for (std::uint32_t e = cell_begin[c]; e < cell_begin[c + 1]; ++e) {
          const std::uint32_t idx = entries[e].idx;
          const Eigen::Vector3f& p = (idx & kTarget) ? target[idx & ~kTarget] : source[idx];
          z_lo = std::min(z_lo, p.z()), z_hi = std::max(z_hi, p.z());
          if (idx & kTarget) {
            t.push_back(p.head<2>().cast<double>());
          } else {
            s.push_back(p.head<2>().cast<double>());
            if (source_times) time_sum += (*source_times)[idx];
          }
        }
    if (z_hi - z_lo < opts.min_height_m) continue;
    if (s.size() < opts.min_cloud_points || t.size() < opts.min_cloud_points) continue;
    Pole pole;
    pole.source_points = s.size();
    pole.target_points = t.size();
    pole.time = time_sum / static_cast<double>(s.size());
    pole.height_m = z_hi - z_lo;
    if (!fit_pair(s, t, pole)) continue;
    if (pole.radius < opts.min_radius_m || pole.radius > opts.max_radius_m || pole.rms_m > opts.max_rms_m) continue;
    if ((pole.source_centre - pole.target_centre).norm() > opts.max_offset_m) continue;
    poles.push_back(pole);
  }
  return poles;
}

OffsetLine fit_offset_line(const std::vector<double>& offsets, const std::vector<double>& times, double t_ref, bool with_slope,
                           double min_gap_s) {
  OffsetLine l;
  const std::size_t n = offsets.size();
  if (n == 0) return l;
  if (with_slope) {
    std::vector<double> slopes;
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t b = a + 1; b < n; ++b) {
        const double dt = times[b] - times[a];
        if (std::abs(dt) >= min_gap_s) slopes.push_back((offsets[b] - offsets[a]) / dt);
      }
    if (!slopes.empty() && slopes.size() >= n - 1) l.slope = median_of(slopes);
  }
  std::vector<double> level(n);
  for (std::size_t i = 0; i < n; ++i) level[i] = offsets[i] - l.slope * (times[i] - t_ref);
  l.level = median_of(level);
  for (auto& x : level) x = std::abs(x - l.level);
  l.mad = median_of(level);
  return l;
}

OffsetCurve fit_offset_curve(const std::vector<double>& offsets, const std::vector<double>& times, double t_ref, double min_gap_s) {
  OffsetCurve c;
  const std::size_t n = offsets.size();
  std::vector<double> curves;
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = a + 1; b < n; ++b)
      for (std::size_t d = b + 1; d < n; ++d) {
        const double ab = times[b] - times[a], ad = times[d] - times[a], bd = times[d] - times[b];
        if (std::min({std::abs(ab), std::abs(ad), std::abs(bd)}) < min_gap_s) continue;
        // The second divided difference: the parabola's curvature through the three.
        curves.push_back(((offsets[d] - offsets[b]) / bd - (offsets[b] - offsets[a]) / ab) / ad);
      }
  if (!curves.empty()) c.curve = median_of(curves);
  std::vector<double> rest(n);
  for (std::size_t i = 0; i < n; ++i) rest[i] = offsets[i] - c.curve * (times[i] - t_ref) * (times[i] - t_ref);
  const OffsetLine l = fit_offset_line(rest, times, t_ref, true, min_gap_s);
  c.level = l.level;
  c.slope = l.slope;
  c.mad = l.mad;
  return c;
}

double time_coverage(std::vector<double> pole_times, const std::vector<double>& times, const std::vector<std::uint32_t>& counts,
                     double reach_s) {
  std::sort(pole_times.begin(), pole_times.end());
  double all = 0.0, near = 0.0;
  for (std::size_t i = 0; i < times.size(); ++i) {
    const double t = times[i], w = counts[i];
    all += w;
    const auto it = std::lower_bound(pole_times.begin(), pole_times.end(), t);
    if ((it != pole_times.end() && *it - t <= reach_s) || (it != pole_times.begin() && t - *(it - 1) <= reach_s)) near += w;
  }
  return all > 0 ? near / all : 0.0;
}

}  // namespace sscreg::fine
