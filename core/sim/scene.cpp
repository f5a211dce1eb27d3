#include "core/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/sim/rng.hpp"

namespace sscreg::sim {

const char* label_name(Label l) {
  switch (l) {
    case Label::kRoad: return "road";
    case Label::kSidewalk: return "sidewalk";
    case Label::kCurb: return "curb";
    case Label::kGrass: return "grass";
    case Label::kBuilding: return "building";
    case Label::kWindow: return "window";
    case Label::kBalcony: return "balcony";
    case Label::kPole: return "pole";
    case Label::kTrunk: return "trunk";
    case Label::kCrown: return "crown";
    case Label::kCarParked: return "car_parked";
    case Label::kCarMoving: return "car_moving";
    case Label::kPedestrian: return "pedestrian";
    case Label::kNoise: return "noise";
  }
  return "unknown";
}

std::uint8_t asprs_class(Label l) {
  switch (l) {
    case Label::kRoad: return 11;       // road surface
    case Label::kSidewalk: case Label::kCurb: return 2;  // ground
    case Label::kGrass: return 3;       // low vegetation
    case Label::kBuilding: case Label::kWindow: case Label::kBalcony: return 6;
    case Label::kTrunk: case Label::kCrown: return 5;  // high vegetation
    case Label::kCarParked: return 64;
    case Label::kCarMoving: return 65;
    case Label::kPedestrian: return 66;
    case Label::kPole: return 67;
    case Label::kNoise: return 7;  // low point (noise)
  }
  return 1;
}

bool is_dynamic(Label l) { return l == Label::kCarParked || l == Label::kCarMoving || l == Label::kPedestrian; }
bool is_vegetation(Label l) { return l == Label::kTrunk || l == Label::kCrown || l == Label::kGrass; }

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Eigen::Vector3d rot_z(const Eigen::Vector3d& v, double c, double s) {
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z()};
}

// Slab test of a ray against an axis-aligned box [-h, h]; returns entry/exit and axes.
bool slab(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
          double& t_near, double& t_far, int& axis_near, int& axis_far) {
  t_near = -kInf;
  t_far = kInf;
  axis_near = axis_far = 0;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (o[a] < lo[a] || o[a] > hi[a]) return false;
      continue;
    }
    double t1 = (lo[a] - o[a]) / d[a], t2 = (hi[a] - o[a]) / d[a];
    if (t1 > t2) std::swap(t1, t2);
    if (t1 > t_near) { t_near = t1; axis_near = a; }
    if (t2 < t_far) { t_far = t2; axis_far = a; }
    if (t_near > t_far) return false;
  }
  return true;
}

// Is (u along the face, v height above the base) inside a window of building b?
bool in_window(const Primitive& b, double u_from_edge, double face_width, double v, double height) {
  const double margin = 1.0;
  if (u_from_edge < margin || u_from_edge > face_width - margin || v > height - 1.0) return false;
  const double fv = std::fmod(v, b.floor_h);
  if (fv < b.sill || fv > b.sill + b.win_h) return false;
  const double uu = std::fmod(u_from_edge - margin, b.win_pitch);
  const double half_gap = 0.5 * (b.win_pitch - b.win_w);
  return uu >= half_gap && uu <= b.win_pitch - half_gap;
}

}  // namespace

Scene::Scene(std::vector<Primitive> prims, double cell_m) : prims_(std::move(prims)), cell_(cell_m) {
  std::vector<Eigen::Vector4d> boxes;  // xy AABB per static primitive (minx, miny, maxx, maxy)
  min_ = Eigen::Vector2d::Constant(kInf);
  max_ = Eigen::Vector2d::Constant(-kInf);
  for (std::uint32_t i = 0; i < prims_.size(); ++i) {
    const Primitive& p = prims_[i];
    Eigen::Vector4d b;
    switch (p.shape) {
      case Shape::kBox:
      case Shape::kBuilding: {
        const double c = std::abs(std::cos(p.yaw)), s = std::abs(std::sin(p.yaw));
        const double ex = c * p.h.x() + s * p.h.y(), ey = s * p.h.x() + c * p.h.y();
        b = {p.c.x() - ex, p.c.y() - ey, p.c.x() + ex, p.c.y() + ey};
        break;
      }
      case Shape::kHeightPlane: b = {p.lo.x(), p.lo.y(), p.hi.x(), p.hi.y()}; break;
      case Shape::kCylinder: b = {p.c.x() - p.h.x(), p.c.y() - p.h.x(), p.c.x() + p.h.x(), p.c.y() + p.h.x()}; break;
      case Shape::kCrown: b = {p.c.x() - p.h.x(), p.c.y() - p.h.y(), p.c.x() + p.h.x(), p.c.y() + p.h.y()}; break;
    }
    boxes.push_back(b);
    if (p.moving()) {
      dynamic_.push_back(i);
      continue;
    }
    min_ = min_.cwiseMin(b.head<2>());
    max_ = max_.cwiseMax(b.tail<2>());
  }
  if (!(min_.x() <= max_.x())) {
    min_ = max_ = Eigen::Vector2d::Zero();
  }
  min_ -= Eigen::Vector2d::Constant(1.0);
  max_ += Eigen::Vector2d::Constant(1.0);
  nx_ = std::max(1, static_cast<int>(std::ceil((max_.x() - min_.x()) / cell_)));
  ny_ = std::max(1, static_cast<int>(std::ceil((max_.y() - min_.y()) / cell_)));
  std::vector<std::vector<std::uint32_t>> cells(static_cast<std::size_t>(nx_) * ny_);
  for (std::uint32_t i = 0; i < prims_.size(); ++i) {
    if (prims_[i].moving()) continue;
    const auto& b = boxes[i];
    const int x0 = std::clamp(static_cast<int>((b[0] - min_.x()) / cell_), 0, nx_ - 1);
    const int y0 = std::clamp(static_cast<int>((b[1] - min_.y()) / cell_), 0, ny_ - 1);
    const int x1 = std::clamp(static_cast<int>((b[2] - min_.x()) / cell_), 0, nx_ - 1);
    const int y1 = std::clamp(static_cast<int>((b[3] - min_.y()) / cell_), 0, ny_ - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) cells[static_cast<std::size_t>(y) * nx_ + x].push_back(i);
  }
  cell_start_.assign(cells.size() + 1, 0);
  for (std::size_t c = 0; c < cells.size(); ++c) cell_start_[c + 1] = cell_start_[c] + static_cast<std::uint32_t>(cells[c].size());
  cell_items_.reserve(cell_start_.back());
  for (const auto& c : cells) cell_items_.insert(cell_items_.end(), c.begin(), c.end());
}

bool Scene::intersect(std::uint32_t index, const Ray& ray, double t_min, double t_max, double time,
                      std::uint64_t ray_key, Hit& hit) const {
  const Primitive& p = prims_[index];
  Eigen::Vector3d centre = p.c;
  if (p.moving()) {
    if (time < p.t_begin || time > p.t_end) return false;
    centre += p.velocity * (time - p.t0);
  }
  switch (p.shape) {
    case Shape::kBox:
    case Shape::kBuilding: {
      const double c = std::cos(p.yaw), s = std::sin(p.yaw);
      const Eigen::Vector3d o = rot_z(ray.o - centre, c, -s), d = rot_z(ray.d, c, -s);
      double tn, tf;
      int an, af;
      if (!slab(o, d, -p.h, p.h, tn, tf, an, af) || tn < t_min || tn > t_max) return false;
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[an] = d[an] > 0 ? -1.0 : 1.0;
      Label label = p.label;
      double t = tn;
      if (p.shape == Shape::kBuilding && an != 2) {
        const Eigen::Vector3d q = o + tn * d;
        const int ua = 1 - an;  // horizontal axis along the face
        if (in_window(p, q[ua] + p.h[ua], 2 * p.h[ua], q.z() + p.h.z(), 2 * p.h.z())) {
          // Enter the recess: the ray leaves the window cavity through its back or reveals.
          const double fv = std::fmod(q.z() + p.h.z(), p.floor_h);
          const double z_lo = q.z() - (fv - p.sill), z_hi = z_lo + p.win_h;
          const double u_from_edge = q[ua] + p.h[ua];
          const double uu = std::fmod(u_from_edge - 1.0, p.win_pitch);
          const double half_gap = 0.5 * (p.win_pitch - p.win_w);
          const double u_lo = q[ua] - (uu - half_gap), u_hi = u_lo + p.win_w;
          Eigen::Vector3d lo, hi;
          const double face = n[an] > 0 ? p.h[an] : -p.h[an];
          lo[an] = std::min(face, face - n[an] * p.recess);
          hi[an] = std::max(face, face - n[an] * p.recess);
          lo[ua] = u_lo; hi[ua] = u_hi;
          lo.z() = z_lo; hi.z() = z_hi;
          double cn, cf;
          int can, caf;
          if (slab(o, d, lo - Eigen::Vector3d::Constant(1e-9), hi + Eigen::Vector3d::Constant(1e-9), cn, cf, can, caf) &&
              cf > tn && cf <= t_max) {
            t = cf;
            n = Eigen::Vector3d::Zero();
            n[caf] = d[caf] > 0 ? -1.0 : 1.0;
            label = Label::kWindow;
          }
        }
      }
      hit.t = t;
      hit.normal = rot_z(n, c, s);
      hit.primitive = index;
      hit.label = label;
      return true;
    }
    case Shape::kHeightPlane: {
      const double denom = ray.d.z() - p.p[1] * ray.d.x() - p.p[2] * ray.d.y();
      if (std::abs(denom) < 1e-12) return false;
      const double t = (p.p[0] + p.p[1] * ray.o.x() + p.p[2] * ray.o.y() - ray.o.z()) / denom;
      if (t < t_min || t > t_max) return false;
      const double x = ray.o.x() + t * ray.d.x(), y = ray.o.y() + t * ray.d.y();
      if (x < p.lo.x() || x > p.hi.x() || y < p.lo.y() || y > p.hi.y()) return false;
      Eigen::Vector3d n = Eigen::Vector3d(-p.p[1], -p.p[2], 1.0).normalized();
      if (n.dot(ray.d) > 0) n = -n;
      hit = {t, n, index, p.label};
      return true;
    }
    case Shape::kCylinder: {
      const double r = p.h.x();
      const Eigen::Vector2d o(ray.o.x() - centre.x(), ray.o.y() - centre.y());
      const Eigen::Vector2d d(ray.d.x(), ray.d.y());
      double best = kInf;
      Eigen::Vector3d n;
      const double a = d.squaredNorm();
      if (a > 1e-15) {
        const double b = o.dot(d), cc = o.squaredNorm() - r * r;
        const double disc = b * b - a * cc;
        if (disc >= 0) {
          const double t = (-b - std::sqrt(disc)) / a;
          const double z = ray.o.z() + t * ray.d.z();
          if (t >= t_min && t <= t_max && z >= centre.z() - p.h.z() && z <= centre.z() + p.h.z()) {
            best = t;
            const Eigen::Vector2d q = o + t * d;
            n = Eigen::Vector3d(q.x(), q.y(), 0.0) / r;
          }
        }
      }
      if (ray.d.z() < -1e-12) {
        const double t = (centre.z() + p.h.z() - ray.o.z()) / ray.d.z();
        if (t >= t_min && t <= t_max && t < best && (o + t * d).squaredNorm() <= r * r) {
          best = t;
          n = Eigen::Vector3d::UnitZ();
        }
      }
      if (best == kInf) return false;
      hit = {best, n, index, p.label};
      return true;
    }
    case Shape::kCrown: {
      const Eigen::Vector3d o = (ray.o - centre).cwiseQuotient(p.h), d = ray.d.cwiseQuotient(p.h);
      const double a = d.squaredNorm(), b = o.dot(d), cc = o.squaredNorm() - 1.0;
      const double disc = b * b - a * cc;
      if (disc < 0) return false;
      const double sq = std::sqrt(disc);
      const double t0 = (-b - sq) / a, t1 = (-b + sq) / a;
      const double enter = std::max(t0, t_min), leave = std::min(t1, t_max);
      if (enter >= leave) return false;
      Rng rng(hash_keys(ray_key, index, 0xC0C0));
      const double s = -std::log(1.0 - rng.uniform()) / p.density;
      if (enter + s >= leave) return false;
      hit = {enter + s, -ray.d, index, p.label};
      return true;
    }
  }
  return false;
}

bool Scene::cast(const Ray& ray, double t_min, double t_max, double time, std::uint64_t ray_key, Hit& hit,
                 bool include_dynamic) const {
  thread_local std::vector<std::uint64_t> stamp;
  thread_local std::uint64_t ray_id = 0;
  if (stamp.size() != prims_.size()) stamp.assign(prims_.size(), 0);
  ++ray_id;
  bool found = false;
  Hit h;
  double best = t_max;
  if (include_dynamic) {
    for (std::uint32_t i : dynamic_)
      if (intersect(i, ray, t_min, best, time, ray_key, h)) {
        best = h.t;
        hit = h;
        found = true;
      }
  }
  // Clip the ray to the grid's xy box, then walk the cells it crosses (2D DDA).
  double t0 = t_min, t1 = best;
  for (int a = 0; a < 2; ++a) {
    if (std::abs(ray.d[a]) < 1e-15) {
      if (ray.o[a] < min_[a] || ray.o[a] > max_[a]) return found;
      continue;
    }
    double ta = (min_[a] - ray.o[a]) / ray.d[a], tb = (max_[a] - ray.o[a]) / ray.d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return found;
  const Eigen::Vector3d start = ray.o + t0 * ray.d;
  int cx = std::clamp(static_cast<int>((start.x() - min_.x()) / cell_), 0, nx_ - 1);
  int cy = std::clamp(static_cast<int>((start.y() - min_.y()) / cell_), 0, ny_ - 1);
  const int sx = ray.d.x() > 0 ? 1 : -1, sy = ray.d.y() > 0 ? 1 : -1;
  auto next_boundary = [&](int a, int cell, int step) {
    if (std::abs(ray.d[a]) < 1e-15) return kInf;
    const double edge = min_[a] + (cell + (step > 0 ? 1 : 0)) * cell_;
    return (edge - ray.o[a]) / ray.d[a];
  };
  double tx = next_boundary(0, cx, sx), ty = next_boundary(1, cy, sy);
  const double dtx = std::abs(ray.d.x()) < 1e-15 ? kInf : cell_ / std::abs(ray.d.x());
  const double dty = std::abs(ray.d.y()) < 1e-15 ? kInf : cell_ / std::abs(ray.d.y());
  while (true) {
    const std::size_t c = static_cast<std::size_t>(cy) * nx_ + cx;
    for (std::uint32_t k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
      const std::uint32_t i = cell_items_[k];
      if (stamp[i] == ray_id) continue;
      stamp[i] = ray_id;
      if (intersect(i, ray, t_min, best, time, ray_key, h)) {
        best = h.t;
        hit = h;
        found = true;
      }
    }
    const double cell_exit = std::min(tx, ty);
    if (best <= cell_exit || cell_exit > t1) break;
    if (tx < ty) {
      cx += sx;
      tx += dtx;
      if (cx < 0 || cx >= nx_) break;
    } else {
      cy += sy;
      ty += dty;
      if (cy < 0 || cy >= ny_) break;
    }
  }
  return found;
}

}  // namespace sscreg::sim
