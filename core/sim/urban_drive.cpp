#include "core/sim/urban_drive.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>

#include <tbb/parallel_for.h>

#include "core/cloud/cloud.hpp"
#include "core/io/atomic_file.hpp"
#include "core/io/las_header.hpp"
#include "core/io/las_io.hpp"
#include "core/io/trajectory.hpp"
#include "core/sim/rng.hpp"

namespace sscreg::sim {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kRoadHalf = 5.0;      // carriageway half width (lane + parking)
constexpr double kSidewalk = 3.5;      // sidewalk width
constexpr double kCurbHeight = 0.12;
constexpr double kCrossSlope = 0.02;   // road crown
constexpr double kGrade = 0.004;       // along the street
constexpr double kLane = 2.5;          // platform lane offset from the centre line
constexpr double kTrajDt = 0.01;       // 100 Hz trajectory
constexpr std::uint64_t kStreamSource = 1, kStreamRefMls = 2, kStreamAls = 3;

double sidewalk_height(double x, double y) {
  // Sidewalk top: curb height above the road edge, sloping 1.5% down towards the road.
  const double edge = kGrade * x - kCrossSlope * kRoadHalf + kCurbHeight;
  return edge + 0.015 * (std::abs(y) - kRoadHalf);
}

Primitive box(Label l, Eigen::Vector3d c, Eigen::Vector3d h, double yaw = 0.0) {
  Primitive p;
  p.shape = Shape::kBox;
  p.label = l;
  p.c = c;
  p.h = h;
  p.yaw = yaw;
  return p;
}

Primitive height_plane(Label l, double a, double b, double c, Eigen::Vector2d lo, Eigen::Vector2d hi) {
  Primitive p;
  p.shape = Shape::kHeightPlane;
  p.label = l;
  p.p = {a, b, c};
  p.lo = lo;
  p.hi = hi;
  return p;
}

Primitive cylinder(Label l, Eigen::Vector3d c, double r, double half_h) {
  Primitive p;
  p.shape = Shape::kCylinder;
  p.label = l;
  p.c = c;
  p.h = {r, r, half_h};
  return p;
}

std::uint16_t reflectivity(Label l) {
  switch (l) {
    case Label::kRoad: return 9000;
    case Label::kSidewalk: case Label::kCurb: return 16000;
    case Label::kGrass: return 22000;
    case Label::kBuilding: case Label::kBalcony: return 26000;
    case Label::kWindow: return 5000;
    case Label::kPole: return 30000;
    case Label::kTrunk: case Label::kCrown: return 20000;
    case Label::kCarParked: case Label::kCarMoving: return 40000;
    case Label::kPedestrian: return 14000;
    case Label::kNoise: return 3000;
  }
  return 10000;
}

}  // namespace

double road_height(double x, double y) { return kGrade * x - kCrossSlope * std::abs(y); }

nlohmann::json DriveConfig::to_json() const {
  return {{"preset", preset},
          {"seed", seed},
          {"street_length_m", street_length_m},
          {"park", {park_from, park_to}},
          {"cruise_speed_mps", cruise_speed_mps},
          {"stop_at", stop_at},
          {"stop_s", stop_s},
          {"head_tilt_deg", head_tilt_deg},
          {"profile_hz", profile_hz},
          {"points_per_profile", points_per_profile},
          {"range_noise_m", range_noise_m},
          {"noise_returns", noise_returns},
          {"max_range_m", max_range_m},
          {"max_translation_m", max_translation_m},
          {"max_rotation_deg", max_rotation_deg},
          {"reset_ratio", reset_ratio},
          {"initial_error_m", {initial_error_m.x(), initial_error_m.y(), initial_error_m.z()}},
          {"global_offset", global_offset},
          {"als_points_per_m2", als_points_per_m2},
          {"als_noise_m", als_noise_m},
          {"reference_airborne", reference_airborne},
          {"reference_mobile", reference_mobile},
          {"ref_mls_profile_hz", ref_mls_profile_hz},
          {"ref_mls_points_per_profile", ref_mls_points_per_profile},
          {"utm_origin", {utm_origin.x(), utm_origin.y(), utm_origin.z()}},
          {"street_azimuth_deg", street_azimuth_deg},
          {"gps_start_s", gps_start_s},
          {"classify_source", classify_source}};
}

std::vector<std::string> preset_names() { return {"tiny", "street", "park", "coarse", "city"}; }

Result<DriveConfig> preset(const std::string& name, std::uint64_t seed) {
  DriveConfig c;
  c.preset = name;
  c.seed = seed;
  if (name == "tiny") {
    // Unit tests: a short street, a short stop, sparse profiles (~0.5M points).
    c.street_length_m = 140.0;
    c.park_from = 0.6;
    c.park_to = 0.75;
    c.stop_s = 6.0;
    c.cruise_speed_mps = 5.0;
    c.profile_hz = 20.0;
    c.points_per_profile = 360;
    c.moving_cars = 2;
    c.pedestrians = 4;
    c.als_points_per_m2 = 10.0;
    c.ref_mls_profile_hz = 40.0;
    c.ref_mls_points_per_profile = 360;
  } else if (name == "street") {
  } else if (name == "park") {
    c.park_from = 0.3;
    c.park_to = 0.75;
  } else if (name == "coarse") {
    c.global_offset = true;
  } else if (name == "city") {
    // Benchmarks: 1.25 km street driven out and back (2.5 km), 100M+ points.
    c.street_length_m = 1250.0;
    c.park_from = 0.45;
    c.park_to = 0.52;
    c.cruise_speed_mps = 8.0;
    c.profile_hz = 220.0;
    c.points_per_profile = 1100;
    c.moving_cars = 20;
    c.pedestrians = 40;
    c.max_translation_m = 0.3;
    c.max_rotation_deg = 0.2;
  } else {
    return invalid_argument("unknown simulator preset '{}', expected one of: tiny, street, park, coarse, city", name);
  }
  return c;
}

UrbanDrive::UrbanDrive(DriveConfig config) : config_(std::move(config)) {
  road_half_width_ = kRoadHalf;
  build_scene();
  build_trajectory();
  const double az = config_.street_azimuth_deg * kDeg;
  T_abs_local_.topLeftCorner<3, 3>() = Eigen::AngleAxisd(az, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_abs_local_.topRightCorner<3, 1>() = config_.utm_origin;
  if (config_.global_offset) {
    // Rotate the recorded drive about its own centre, then shift it.
    const Eigen::Vector3d centre = to_abs(Eigen::Vector3d(0.5 * config_.street_length_m, 0.0, 0.0));
    const Eigen::Matrix3d R = Eigen::AngleAxisd(config_.global_yaw_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T_offset_.topLeftCorner<3, 3>() = R;
    T_offset_.topRightCorner<3, 1>() = centre - R * centre + config_.global_translation_m;
  }
  drift_ = DriftModel::random(config_.seed, t_begin(), t_end() - t_begin(), config_.max_translation_m,
                              config_.max_rotation_deg, t_uturn_end_, config_.reset_ratio);
  drift_.offset = {config_.initial_error_m.x(), config_.initial_error_m.y(), config_.initial_error_m.z()};
}

Eigen::Vector3d UrbanDrive::to_abs(const Eigen::Vector3d& local) const {
  return T_abs_local_.topLeftCorner<3, 3>() * local + T_abs_local_.topRightCorner<3, 1>();
}

void UrbanDrive::build_scene() {
  Rng rng(hash_keys(config_.seed, 0x5CE7E));
  const double L = config_.street_length_m;
  const double x_min = -30.0, x_max = L + 30.0;
  const double park0 = config_.park_from * L, park1 = config_.park_to * L;
  std::vector<Primitive> prims;

  // Ground: crowned road, curbs, sidewalks; grass and open ground behind.
  const double seg = 20.0;
  for (double x0 = x_min; x0 < x_max; x0 += seg) {
    const double x1 = std::min(x_max, x0 + seg);
    prims.push_back(height_plane(Label::kRoad, 0.0, kGrade, -kCrossSlope, {x0, 0.0}, {x1, kRoadHalf}));
    prims.push_back(height_plane(Label::kRoad, 0.0, kGrade, kCrossSlope, {x0, -kRoadHalf}, {x1, 0.0}));
    for (int side : {-1, 1}) {
      const bool park = x1 > park0 && x0 < park1;
      const double a = kGrade * 0 - kCrossSlope * kRoadHalf + kCurbHeight - 0.015 * kRoadHalf;
      // z = a + grade x + 0.015 |y|  (side-specific sign on y)
      prims.push_back(height_plane(park ? Label::kGrass : Label::kSidewalk, a, kGrade, side * 0.015,
                                   {x0, side > 0 ? kRoadHalf : -kRoadHalf - kSidewalk - 60.0},
                                   {x1, side > 0 ? kRoadHalf + kSidewalk + 60.0 : -kRoadHalf}));
      // Curb: a thin box whose road-facing side is the curb face.
      const double zc = kGrade * 0.5 * (x0 + x1) - kCrossSlope * kRoadHalf;
      prims.push_back(box(Label::kCurb, {0.5 * (x0 + x1), side * (kRoadHalf + 0.075), zc + 0.5 * kCurbHeight - 0.15},
                          {0.5 * (x1 - x0), 0.075, 0.5 * kCurbHeight + 0.15}));
    }
  }

  // Building blocks on both sides, separated by side streets; none in the park stretch.
  const double front = kRoadHalf + kSidewalk;  // facade line at zero setback
  for (int side : {-1, 1}) {
    double x = 0.0;
    while (x < L) {
      const double block = rng.uniform(config_.block_min_m, config_.block_max_m);
      const double bx0 = x, bx1 = std::min(L, x + block);
      x = bx1 + 12.0;  // side street
      // Side street: road surface continuing away from the main street, and facades along it.
      if (bx1 < L - 5.0 && !(bx1 + 12.0 > park0 && bx1 < park1)) {
        prims.push_back(height_plane(Label::kRoad, kCurbHeight * 0.5, kGrade, 0.0,
                                     {bx1, side > 0 ? kRoadHalf : -kRoadHalf - 70.0},
                                     {bx1 + 12.0, side > 0 ? kRoadHalf + 70.0 : -kRoadHalf}));
        for (int k = 0; k < 3; ++k) {  // buildings lining the side street (facades face along x)
          const double depth = rng.uniform(10.0, 16.0), h = rng.uniform(12.0, 22.0);
          const double y0 = front + 22.0 + k * 18.0;
          for (double sx : {bx1 - 0.5 * depth - 2.5, bx1 + 12.0 + 0.5 * depth + 2.5}) {
            Primitive b = box(Label::kBuilding, {sx, side * (y0 + 7.0), 0.5 * h - 0.5}, {0.5 * depth, 7.5, 0.5 * h + 0.5});
            b.shape = Shape::kBuilding;
            b.recess = rng.uniform(0.12, 0.25);
            prims.push_back(b);
          }
        }
      }
      double bx = bx0;
      while (bx < bx1 - 4.0) {
        const double w = std::min(bx1 - bx, rng.uniform(9.0, 22.0));
        const double cx = bx + 0.5 * w;
        bx += w;
        if (cx > park0 - 4.0 && cx < park1 + 4.0) continue;
        const double setback = rng.chance(0.35) ? rng.uniform(0.3, 1.5) : 0.0;
        const double depth = rng.uniform(12.0, 18.0), h = rng.uniform(11.0, 25.0);
        const double y_front = front + setback;
        Primitive b = box(Label::kBuilding, {cx, side * (y_front + 0.5 * depth), 0.5 * h - 0.5},
                          {0.5 * w, 0.5 * depth, 0.5 * h + 0.5});
        b.shape = Shape::kBuilding;
        b.win_pitch = rng.uniform(2.6, 3.6);
        b.win_w = std::min(b.win_pitch - 0.8, rng.uniform(1.0, 1.6));
        b.floor_h = rng.uniform(3.0, 3.6);
        b.recess = rng.uniform(0.12, 0.25);
        prims.push_back(b);
        if (rng.chance(0.4)) {  // balconies on floors 1.. on a few window columns
          const int floors = static_cast<int>(h / b.floor_h) - 1;
          for (int f = 1; f < floors; ++f)
            for (double u = bx - w + 2.0; u < bx - 3.0; u += 2 * b.win_pitch) {
              const double zf = f * b.floor_h - 0.5;
              const double yb = side * (y_front - 0.6);
              prims.push_back(box(Label::kBalcony, {u + 1.2, yb, zf + 0.1}, {1.2, 0.6, 0.1}));
              prims.push_back(box(Label::kBalcony, {u + 1.2, side * (y_front - 1.17), zf + 0.6}, {1.2, 0.03, 0.45}));
            }
        }
      }
    }
  }

  // Poles along the curbs; trees in the park and a few in the street.
  for (double px = 8.0; px < L; px += 25.0)
    for (int side : {-1, 1}) {
      const double y = side * (kRoadHalf + 0.6);
      const double z0 = sidewalk_height(px, y);
      prims.push_back(cylinder(Label::kPole, {px + (side > 0 ? 0.0 : 12.0), y, z0 + 4.0}, 0.09, 4.0));
    }
  auto tree = [&](double tx, double ty) {
    const double z0 = sidewalk_height(tx, ty);
    const double trunk = rng.uniform(2.5, 3.5), r = rng.uniform(2.0, 3.2);
    prims.push_back(cylinder(Label::kTrunk, {tx, ty, z0 + 0.5 * trunk + r * 0.4}, rng.uniform(0.12, 0.2), 0.5 * trunk + r * 0.4));
    Primitive crown;
    crown.shape = Shape::kCrown;
    crown.label = Label::kCrown;
    crown.c = {tx, ty, z0 + trunk + r};
    crown.h = {r, r, r * rng.uniform(0.9, 1.2)};
    crown.density = rng.uniform(0.6, 1.2);
    prims.push_back(crown);
  };
  for (double tx = park0 + 4.0; tx < park1 - 2.0; tx += rng.uniform(6.0, 10.0))
    for (int side : {-1, 1}) tree(tx + rng.uniform(-1.0, 1.0), side * rng.uniform(kRoadHalf + 2.5, kRoadHalf + 25.0));
  for (double tx = 20.0; tx < L - 10.0; tx += rng.uniform(40.0, 70.0)) tree(tx, (rng.chance(0.5) ? 1 : -1) * (kRoadHalf + 1.8));

  std::vector<Primitive> statics = prims;

  // Parked cars in the parking lanes (not near the U-turn), moving cars, pedestrians.
  auto car = [&](Label l, Eigen::Vector3d c, double yaw, Eigen::Vector3d v, double t0, double tb, double te) {
    Primitive body = box(l, c + Eigen::Vector3d(0, 0, 0.65), {2.2, 0.9, 0.4}, yaw);
    Primitive cabin = box(l, c + Eigen::Vector3d(0, 0, 1.3), {1.2, 0.8, 0.28}, yaw);
    for (auto* p : {&body, &cabin}) {
      p->velocity = v;
      p->t0 = t0;
      p->t_begin = tb;
      p->t_end = te;
      prims.push_back(*p);
    }
  };
  const int parked = static_cast<int>(config_.parked_cars_per_100m * L / 100.0);
  for (int k = 0; k < parked; ++k) {
    const double cx = rng.uniform(5.0, L - 35.0);
    const int side = rng.chance(0.5) ? 1 : -1;
    const double cy = side * (kRoadHalf - 1.1);
    car(Label::kCarParked, {cx, cy, road_height(cx, cy)}, rng.uniform(-0.03, 0.03), Eigen::Vector3d::Zero(), 0, -1e300, 1e300);
  }
  const double t0 = config_.gps_start_s;
  for (int k = 0; k < config_.moving_cars; ++k) {
    const int dir = k % 2 ? 1 : -1;
    const double speed = rng.uniform(7.0, 12.0);
    const double cy = dir > 0 ? -1.0 : 1.0;
    // Moves along x from `start` at time t0 + offset; exists while on the street.
    const double toff = rng.uniform(0.0, 120.0);
    const double tb = t0 + toff, te = tb + L / speed;
    const double x_at_tb = dir > 0 ? 0.0 : L;
    car(Label::kCarMoving, {x_at_tb, cy, road_height(x_at_tb, cy)}, 0.0, {dir * speed, 0.0, 0.0}, tb, tb, te);
  }
  for (int k = 0; k < config_.pedestrians; ++k) {
    const int side = rng.chance(0.5) ? 1 : -1;
    const double px = rng.uniform(5.0, L - 5.0), py = side * (kRoadHalf + rng.uniform(0.8, 2.5));
    Primitive ped = cylinder(Label::kPedestrian, {px, py, sidewalk_height(px, py) + 0.87}, 0.25, 0.87);
    ped.velocity = {(rng.chance(0.5) ? 1.0 : -1.0) * rng.uniform(0.6, 1.5), 0.0, 0.0};
    ped.t0 = t0;
    prims.push_back(ped);
  }
  scene_ = Scene(std::move(prims));
  static_scene_ = Scene(std::move(statics));
}

void UrbanDrive::build_trajectory() {
  const double L = config_.street_length_m;
  const double x0 = 8.0, x1 = L - 22.0, r = kLane;
  const double La = x1 - x0, Lu = M_PI * r, total = 2 * La + Lu;
  auto path = [&](double s, double& heading) -> Eigen::Vector2d {
    if (s <= La) {
      heading = 0.0;
      return {x0 + s, -kLane};
    }
    if (s <= La + Lu) {
      const double th = (s - La) / r;  // 0..pi
      heading = th;
      return {x1 + r * std::sin(th), -r * std::cos(th)};
    }
    heading = M_PI;
    return {x1 - (s - La - Lu), kLane};
  };
  Rng rng(hash_keys(config_.seed, 0x7EA7));
  const double phase = rng.uniform(0, 2 * M_PI);
  const double s_stop = config_.stop_at * La;
  const double v_u = 2.0, a_acc = 1.0, a_brake = 1.8;
  const double s_u0 = La - 3.0, s_u1 = La + Lu + 3.0;
  double s = 0.0, v = 0.0, t = config_.gps_start_s, wait_until = -1.0;
  bool stopped = false;
  traj_.clear();
  while (s < total) {
    double heading = 0.0;
    const Eigen::Vector2d p = path(s, heading);
    TrajectorySample smp;
    smp.t = t;
    smp.s = s;
    smp.heading = heading;
    smp.sensor = {p.x(), p.y(), road_height(p.x(), p.y()) + config_.sensor_height_m};
    traj_.push_back(smp);
    // Speed law: cruise with slow variations, slow through the U-turn, stop at the light.
    double v_target = config_.cruise_speed_mps * (1.0 + 0.2 * std::sin(2 * M_PI * s / 150.0 + phase));
    if (s > s_u0 && s < s_u1) v_target = v_u;
    if (s < s_u0) v_target = std::min(v_target, std::sqrt(v_u * v_u + 2 * a_brake * (s_u0 - s)));
    if (!stopped) v_target = std::min(v_target, std::sqrt(2 * a_brake * std::max(0.0, s_stop - s)));
    if (!stopped && s_stop - s < 0.05 && v < 0.05) {
      stopped = true;
      wait_until = t + config_.stop_s;
      stop_ = {t, wait_until};
      v = 0.0;
    }
    if (stopped && t < wait_until) v_target = 0.0;
    if (s >= s_u1 && t_uturn_end_ == 0.0) t_uturn_end_ = t;
    const double dv = std::clamp(v_target - v, -a_brake * kTrajDt, a_acc * kTrajDt);
    v = std::max(0.0, v + dv);
    if (!stopped && v < 0.2 && s_stop - s > 0.05) v = std::max(v, 0.2);  // creep up to the line
    s += v * kTrajDt;
    t += kTrajDt;
  }
  if (t_uturn_end_ == 0.0) t_uturn_end_ = t;

  // Reference MLS: out and back along the other lane positions, constant speed, no stop.
  ref_traj_.clear();
  const double ref_t0 = 200000.0;  // week seconds of another week (the reference is older)
  const double step = config_.ref_mls_speed_mps * kTrajDt;
  double rt = ref_t0;
  for (int leg = 0; leg < 2; ++leg) {
    const double y = leg == 0 ? 1.2 : -1.2;
    for (double rs = 0.0; rs <= L - 4.0; rs += step) {
      const double x = leg == 0 ? 2.0 + rs : L - 2.0 - rs;
      TrajectorySample smp;
      smp.t = rt;
      smp.s = leg * (L - 4.0) + rs;
      smp.heading = leg == 0 ? 0.0 : M_PI;
      smp.sensor = {x, y, road_height(x, y) + 2.6};
      ref_traj_.push_back(smp);
      rt += kTrajDt;
    }
    rt += 5.0;
  }
}

TrajectorySample UrbanDrive::pose_at(double t) const {
  if (t <= traj_.front().t) return traj_.front();
  if (t >= traj_.back().t) return traj_.back();
  const double f = (t - traj_.front().t) / kTrajDt;
  std::size_t i = static_cast<std::size_t>(f);
  // Guard against rounding: the samples are at t0 + i dt accumulated.
  while (i + 1 < traj_.size() && traj_[i + 1].t <= t) ++i;
  while (i > 0 && traj_[i].t > t) --i;
  const auto& a = traj_[i];
  const auto& b = traj_[std::min(i + 1, traj_.size() - 1)];
  const double w = b.t > a.t ? (t - a.t) / (b.t - a.t) : 0.0;
  TrajectorySample out;
  out.t = t;
  out.sensor = a.sensor + w * (b.sensor - a.sensor);
  out.heading = a.heading + w * (b.heading - a.heading);
  out.s = a.s + w * (b.s - a.s);
  return out;
}

Eigen::Matrix4d UrbanDrive::error_transform(double t) const {
  Eigen::Matrix3d R;
  Eigen::Vector3d te;
  drift_.error(t, R, te);
  const Eigen::Vector3d c = pose_at(t).sensor;
  Eigen::Matrix4d D = Eigen::Matrix4d::Identity();  // local: p -> c + te + R (p - c)
  D.topLeftCorner<3, 3>() = R;
  D.topRightCorner<3, 1>() = c + te - R * c;
  return T_offset_ * T_abs_local_ * D * T_abs_local_.inverse();
}

Eigen::Vector3d UrbanDrive::recorded_position(const Eigen::Vector3d& true_abs, double t) const {
  return (error_transform(t) * true_abs.homogeneous()).head<3>();
}

Eigen::Vector3d UrbanDrive::true_position(const Eigen::Vector3d& recorded_abs, double t) const {
  const Eigen::Matrix4d Tl = T_abs_local_.inverse() * T_offset_.inverse();
  const Eigen::Vector3d local = (Tl * recorded_abs.homogeneous()).head<3>();
  return to_abs(drift_.invert(local, pose_at(t).sensor, t));
}

std::size_t UrbanDrive::profile_count() const {
  return static_cast<std::size_t>((t_end() - t_begin()) * config_.profile_hz);
}
double UrbanDrive::profile_time(std::size_t j) const { return t_begin() + static_cast<double>(j) / config_.profile_hz; }

void UrbanDrive::scan_profile(const Scene& scene, const TrajectorySample& pose, double t0, double profile_dt, int points,
                              const std::vector<double>& tilts, double noise, std::uint64_t stream, std::size_t j,
                              bool drifted, std::vector<SimPoint>& out) const {
  const int heads = static_cast<int>(tilts.size());
  const double slot = profile_dt / (points * heads);
  for (int i = 0; i < points; ++i) {
    const double alpha = -M_PI + (i + 0.5) * 2 * M_PI / points;
    if (std::cos(alpha) < -0.9) continue;  // the vehicle below the sensor
    for (int h = 0; h < heads; ++h) {
      const double t = t0 + (i * heads + h) * slot;
      const TrajectorySample p = (t == pose.t) ? pose : (drifted ? pose_at(t) : pose);
      const double yaw = p.heading + tilts[static_cast<std::size_t>(h)] * kDeg;
      const Eigen::Vector3d side(-std::sin(yaw), std::cos(yaw), 0.0);
      Ray ray{p.sensor, std::cos(alpha) * Eigen::Vector3d::UnitZ() + std::sin(alpha) * side};
      const std::uint64_t key = hash_keys(config_.seed, stream, j, static_cast<std::uint64_t>(i * heads + h));
      Hit hit;
      if (!scene.cast(ray, 0.5, config_.max_range_m, t, key, hit)) continue;
      Rng rng(key);
      const double dn = noise * rng.normal();
      double range = hit.t + dn;
      if (drifted && config_.noise_returns > 0) {
        Rng air(hash_keys(key, 0x6169722d6e6f6973ull));  // "air-nois"
        if (air.chance(config_.noise_returns) && hit.t > 1.5) {
          range = air.uniform(1.0, hit.t - 0.5);
          hit.label = Label::kNoise;
          hit.normal = -ray.d;
        }
      }
      const Eigen::Vector3d local = ray.o + range * ray.d;
      SimPoint sp;
      sp.t = t;
      sp.true_abs = to_abs(local);
      if (drifted) {
        const Eigen::Vector3d rec_local = drift_.apply(local, p.sensor, t);
        sp.recorded_abs = (T_offset_ * to_abs(rec_local).homogeneous()).head<3>();
      } else {
        sp.recorded_abs = sp.true_abs;
      }
      sp.scan_angle_deg = static_cast<float>(alpha / kDeg);
      const double incidence = std::abs(hit.normal.dot(ray.d));
      sp.intensity = static_cast<std::uint16_t>(std::min(65535.0, reflectivity(hit.label) * (0.3 + 0.7 * incidence) /
                                                                      (1.0 + hit.t / 60.0)));
      sp.primitive = hit.primitive;
      sp.label = hit.label;
      sp.head = static_cast<std::uint8_t>(h);
      sp.noise_m = static_cast<float>(dn);
      sp.ray_key = key;
      out.push_back(sp);
    }
  }
}

void UrbanDrive::scan_source(std::size_t j0, std::size_t j1, std::vector<SimPoint>& out) const {
  const double dt = 1.0 / config_.profile_hz;
  std::vector<std::vector<SimPoint>> parts(j1 - j0);
  tbb::parallel_for(std::size_t(j0), j1, [&](std::size_t j) {
    const double t = profile_time(j);
    scan_profile(scene_, pose_at(t), t, dt, config_.points_per_profile, config_.head_tilt_deg, config_.range_noise_m,
                 kStreamSource, j, true, parts[j - j0]);
  });
  for (auto& p : parts) out.insert(out.end(), p.begin(), p.end());
}

std::size_t UrbanDrive::ref_mls_profile_count() const {
  return static_cast<std::size_t>((ref_traj_.back().t - ref_traj_.front().t) * config_.ref_mls_profile_hz);
}

void UrbanDrive::scan_ref_mls(std::size_t j0, std::size_t j1, std::vector<SimPoint>& out) const {
  const double dt = 1.0 / config_.ref_mls_profile_hz;
  std::vector<std::vector<SimPoint>> parts(j1 - j0);
  tbb::parallel_for(std::size_t(j0), j1, [&](std::size_t j) {
    const double t = ref_traj_.front().t + static_cast<double>(j) * dt;
    // Nearest sample (the reference drive is uniform in time, with a pause between legs).
    auto it = std::lower_bound(ref_traj_.begin(), ref_traj_.end(), t,
                               [](const TrajectorySample& s, double v) { return s.t < v; });
    if (it == ref_traj_.end() || std::abs(it->t - t) > kTrajDt) return;
    TrajectorySample pose = *it;
    pose.t = t;
    scan_profile(static_scene_, pose, t, dt, config_.ref_mls_points_per_profile, {35.0}, config_.ref_mls_noise_m,
                 kStreamRefMls, j, false, parts[j - j0]);
  });
  for (auto& p : parts) out.insert(out.end(), p.begin(), p.end());
}

std::size_t UrbanDrive::als_strip_count() const {
  return static_cast<std::size_t>(std::ceil((config_.street_length_m + 40.0) / 10.0));
}

void UrbanDrive::scan_als(std::size_t strip, std::vector<SimPoint>& out) const {
  // Samples on a jittered grid at the nominal density, seen from two flight lines 800 m up.
  const double spacing = 1.0 / std::sqrt(config_.als_points_per_m2);
  const double x0 = -20.0 + 10.0 * static_cast<double>(strip), x1 = x0 + 10.0;
  const int nx = static_cast<int>(10.0 / spacing), ny = static_cast<int>(100.0 / spacing);
  std::vector<std::vector<SimPoint>> rows(static_cast<std::size_t>(nx));
  const double t_als = 100000.0;  // week seconds of another week
  tbb::parallel_for(0, nx, [&](int ix) {
    for (int iy = 0; iy < ny; ++iy) {
      const std::uint64_t key = hash_keys(config_.seed, kStreamAls, strip * 1000003ull + static_cast<std::uint64_t>(ix), static_cast<std::uint64_t>(iy));
      Rng rng(key);
      const double x = x0 + (ix + rng.uniform()) * spacing;
      if (x >= x1) continue;
      const double y = -50.0 + (iy + rng.uniform()) * spacing;
      const double line_y = rng.chance(0.5) ? 350.0 : -350.0;
      const Eigen::Vector3d aircraft(x + rng.uniform(-20.0, 20.0), line_y, 800.0);
      Ray ray{aircraft, (Eigen::Vector3d(x, y, 0.0) - aircraft).normalized()};
      Hit hit;
      if (!static_scene_.cast(ray, 1.0, 2000.0, t_als, key, hit, false)) continue;
      const Eigen::Vector3d local = ray.o + (hit.t + config_.als_noise_m * rng.normal()) * ray.d +
                                    Eigen::Vector3d(rng.normal(), rng.normal(), 0.0) * 0.5 * config_.als_noise_m;
      SimPoint sp;
      sp.t = t_als + 1e-4 * (static_cast<double>(strip) * nx * ny + ix * ny + iy);
      sp.true_abs = sp.recorded_abs = to_abs(local);
      sp.primitive = hit.primitive;
      sp.label = hit.label;
      sp.ray_key = key;
      sp.intensity = reflectivity(hit.label);
      sp.scan_angle_deg = static_cast<float>(std::atan2(y - line_y, 800.0) / kDeg);
      rows[static_cast<std::size_t>(ix)].push_back(sp);
    }
  });
  for (auto& r : rows) out.insert(out.end(), r.begin(), r.end());
}

nlohmann::json SimulateSummary::to_json() const {
  return {{"source_points", source_points}, {"reference_points", reference_points}, {"als_points", als_points},
          {"ref_mls_points", ref_mls_points}, {"duration_s", duration_s}, {"trajectory_length_m", trajectory_length_m},
          {"seconds", seconds}};
}

namespace {

void to_cloud(const std::vector<SimPoint>& pts, bool recorded, bool classify, std::uint16_t source_id,
              const Eigen::Vector3d& origin, cloud::Cloud& c) {
  using namespace cloud;
  c.origin = origin;
  c.resize(pts.size(), kGpsTime | kIntensity | kReturns | kClassification | kFlags | kScanAngle | kUserData | kPointSourceId);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const SimPoint& p = pts[i];
    c.xyz[i] = ((recorded ? p.recorded_abs : p.true_abs) - origin).cast<float>();
    c.gps_time[i] = p.t;
    c.intensity[i] = p.intensity;
    c.returns[i] = pack_returns(1, 1);
    c.classification[i] = classify ? asprs_class(p.label) : 0;
    c.flags[i] = static_cast<std::uint8_t>((p.head & 3u) << 4);
    c.scan_angle_deg[i] = p.scan_angle_deg;
    c.user_data[i] = classify ? static_cast<std::uint8_t>(p.label) : 0;
    c.point_source_id[i] = source_id ? source_id : static_cast<std::uint16_t>(p.head + 1);
  }
}

io::las::LasHeader sim_layout(const Eigen::Vector3d& offset, const std::string& what) {
  io::las::LasHeader h = io::las::choose_layout(cloud::kGpsTime, offset, /*force_14=*/true);
  h.system_id = "sscreg simulator";
  h.generating_software = "sscreg simulate (" + what + ")";
  h.global_encoding &= static_cast<std::uint16_t>(~0x1u);  // GPS times are week seconds
  return h;
}

}  // namespace

Result<SimulateSummary> write_drive(const DriveConfig& config, const std::string& out_dir, const SimProgress& progress) {
  const auto wall0 = std::chrono::steady_clock::now();
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return make_status(Code::kPermissionDenied, "{}: cannot create output directory: {}", out_dir, ec.message());
  auto report = [&](const std::string& stage, double f) {
    if (progress) progress(stage, f);
  };
  report("scene", 0.0);
  const UrbanDrive drive(config);
  SimulateSummary sum;
  sum.duration_s = drive.t_end() - drive.t_begin();
  sum.trajectory_length_m = drive.trajectory().back().s;

  const Eigen::Vector3d offset = (config.utm_origin / 1000.0).array().round() * 1000.0;
  const Eigen::Vector3d origin = config.utm_origin.array().round();
  const std::string dir = out_dir + "/";
  SSCREG_ASSIGN_OR_RETURN(auto source, io::las::open_writer(dir + "source.las", sim_layout(offset, "source drive")));
  SSCREG_ASSIGN_OR_RETURN(auto truth, io::las::open_writer(dir + "truth.las", sim_layout(offset, "true positions")));
  const std::size_t profiles = drive.profile_count();
  const std::size_t chunk = static_cast<std::size_t>(std::max(1.0, config.profile_hz));  // ~1 s
  std::vector<SimPoint> pts;
  cloud::Cloud batch;
  std::map<std::string, std::uint64_t> by_label;
  for (std::size_t j = 0; j < profiles; j += chunk) {
    pts.clear();
    drive.scan_source(j, std::min(profiles, j + chunk), pts);
    for (const auto& p : pts) ++by_label[label_name(p.label)];
    to_cloud(pts, true, config.classify_source, 0, origin, batch);
    SSCREG_TRY(source->write(batch));
    to_cloud(pts, false, true, 0, origin, batch);
    SSCREG_TRY(truth->write(batch));
    sum.source_points += pts.size();
    report("source", static_cast<double>(j + chunk) / static_cast<double>(profiles));
  }
  SSCREG_TRY(source->close());
  SSCREG_TRY(truth->close());

  SSCREG_ASSIGN_OR_RETURN(auto reference, io::las::open_writer(dir + "reference.las", sim_layout(offset, "reference")));
  for (std::size_t s = 0; config.reference_airborne && s < drive.als_strip_count(); ++s) {
    pts.clear();
    drive.scan_als(s, pts);
    to_cloud(pts, false, true, 1, origin, batch);
    SSCREG_TRY(reference->write(batch));
    sum.als_points += pts.size();
    report("reference (airborne)", static_cast<double>(s + 1) / static_cast<double>(drive.als_strip_count()));
  }
  const std::size_t ref_profiles = drive.ref_mls_profile_count();
  const std::size_t ref_chunk = static_cast<std::size_t>(std::max(1.0, config.ref_mls_profile_hz));
  for (std::size_t j = 0; config.reference_mobile && j < ref_profiles; j += ref_chunk) {
    pts.clear();
    drive.scan_ref_mls(j, std::min(ref_profiles, j + ref_chunk), pts);
    to_cloud(pts, false, true, 2, origin, batch);
    SSCREG_TRY(reference->write(batch));
    sum.ref_mls_points += pts.size();
    report("reference (MLS)", static_cast<double>(j + ref_chunk) / static_cast<double>(ref_profiles));
  }
  SSCREG_TRY(reference->close());
  sum.reference_points = sum.als_points + sum.ref_mls_points;

  // Trajectories: as recorded (drift and offset applied to the sensor position) and true.
  io::Trajectory recorded, truth_traj;
  for (const auto& s : drive.trajectory()) {
    io::Pose p;
    p.time_s = s.t;
    p.rpy = {0.0, 0.0, s.heading + config.street_azimuth_deg * kDeg};
    const Eigen::Vector3d abs = drive.T_abs_local().topLeftCorner<3, 3>() * s.sensor + drive.T_abs_local().topRightCorner<3, 1>();
    p.position = abs;
    truth_traj.poses.push_back(p);
    p.position = drive.recorded_position(abs, s.t);
    recorded.poses.push_back(p);
  }
  SSCREG_TRY(io::write_trajectory_csv(dir + "trajectory.csv", recorded));
  SSCREG_TRY(io::write_trajectory_csv(dir + "truth_trajectory.csv", truth_traj));

  nlohmann::json truth_json;
  auto mat = [](const Eigen::Matrix4d& T) {
    std::vector<double> m;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m.push_back(T(r, c));
    return m;
  };
  truth_json["schema"] = "sscreg.sim.truth/1";
  truth_json["config"] = config.to_json();
  truth_json["drift"] = drive.drift().to_json();
  truth_json["T_abs_local"] = mat(drive.T_abs_local());
  truth_json["T_offset"] = mat(drive.T_offset());
  truth_json["time"] = {{"begin", drive.t_begin()}, {"end", drive.t_end()}, {"uturn_end", drive.t_uturn_end()},
                        {"stop", {drive.stop_interval().first, drive.stop_interval().second}}};
  truth_json["points_by_label"] = by_label;
  truth_json["labels"] = nlohmann::json::object();
  for (int l = 1; l <= static_cast<int>(Label::kNoise); ++l) {
    const auto lab = static_cast<Label>(l);
    truth_json["labels"][label_name(lab)] = {{"user_data", l}, {"asprs_class", asprs_class(lab)},
                                             {"dynamic", is_dynamic(lab)}, {"vegetation", is_vegetation(lab)}};
  }
  truth_json["files"] = {{"source", "source.las"}, {"truth", "truth.las"}, {"reference", "reference.las"},
                         {"trajectory", "trajectory.csv"}, {"truth_trajectory", "truth_trajectory.csv"}};
  truth_json["how_to_recompute"] =
      "truth.las holds every source point's true position in the same order with the same GPS time "
      "(classification = ASPRS class, user_data = label). Exactly: sscreg::sim::UrbanDrive(preset(name, seed))."
      "true_position(recorded, gps_time) inverts the drift: local = T_abs_local^-1 T_offset^-1 recorded; "
      "true_local = c(t) + R(t)^T (local - c(t) - t(t)) with c(t) the true sensor position (truth_trajectory.csv, "
      "street frame = T_abs_local^-1) and R, t from 'drift'.";
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  truth_json["summary"] = sum.to_json();
  SSCREG_ASSIGN_OR_RETURN(io::AtomicFile tf, io::AtomicFile::create(dir + "truth.json"));
  SSCREG_TRY(tf.write(truth_json.dump(2) + "\n"));
  SSCREG_TRY(tf.commit());
  report("done", 1.0);
  return sum;
}

}  // namespace sscreg::sim
