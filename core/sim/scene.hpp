#pragma once
/// \file The synthetic urban scene: analytic primitives (ground planes, buildings with
/// recessed windows, balconies, poles, trees, cars, pedestrians) and a ray caster over a
/// 2D grid. Coordinates are the street frame: x along the main street, y across, z up.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace sscreg::sim {

/// What a surface is; decides dynamics, classification and the reference's content.
enum class Label : std::uint8_t {
  kRoad = 1, kSidewalk, kCurb, kGrass, kBuilding, kWindow, kBalcony, kPole, kTrunk, kCrown,
  kCarParked, kCarMoving, kPedestrian,
  kNoise,  ///< a return from the air (dust, rain, a bird): UrbanDrive's noise_returns
};
const char* label_name(Label l);
/// ASPRS code written to classified outputs (64-67 are user-defined here; docs/SIMULATOR.md).
std::uint8_t asprs_class(Label l);
/// Cars and pedestrians: present only in the source drive.
bool is_dynamic(Label l);
bool is_vegetation(Label l);

struct Ray {
  Eigen::Vector3d o;  ///< origin
  Eigen::Vector3d d;  ///< unit direction
};

struct Hit {
  double t = 0.0;                          ///< distance along the ray, m
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< surface normal (facing the ray)
  std::uint32_t primitive = 0;             ///< index of the primitive hit
  Label label = Label::kRoad;
};

enum class Shape : std::uint8_t { kBox, kBuilding, kHeightPlane, kCylinder, kCrown };

/// One analytic primitive. Fields are used by shape:
///   kBox/kBuilding: centre c, half extents h, yaw; kBuilding adds a window grid.
///   kHeightPlane:   z = p[0] + p[1] x + p[2] y over x in [lo.x, hi.x], y in [lo.y, hi.y].
///   kCylinder:      vertical, axis at c.xy, radius h.x, z from c.z - h.z to c.z + h.z.
///   kCrown:         ellipsoid centre c, radii h, volumetric: hits at an exponential free
///                   path with `density` per metre (foliage lets rays through).
/// Moving primitives (velocity != 0) sit at c + velocity * (t - t0) at time t.
struct Primitive {
  Shape shape = Shape::kBox;
  Label label = Label::kRoad;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  Eigen::Vector3d h = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Zero();
  double density = 0.0;
  // Windows on the vertical faces of a building.
  double win_w = 1.2, win_h = 1.5, win_pitch = 3.0, floor_h = 3.2, sill = 0.9, recess = 0.2;
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  double t0 = 0.0, t_begin = -1e300, t_end = 1e300;  ///< moving objects exist in [t_begin, t_end]

  bool moving() const { return !velocity.isZero(); }
};

struct SceneConfig;

/// The scene and its acceleration grid. Immutable once built; cast() is thread-safe.
class Scene {
 public:
  Scene() = default;
  explicit Scene(std::vector<Primitive> prims, double cell_m = 4.0);

  /// Nearest hit within [t_min, t_max] at time `time` (moving objects), or false.
  /// `ray_key` seeds the volumetric draws so the result is reproducible.
  bool cast(const Ray& ray, double t_min, double t_max, double time, std::uint64_t ray_key, Hit& hit,
            bool include_dynamic = true) const;

  /// Intersection of one primitive (no grid); exposed for tests.
  bool intersect(std::uint32_t index, const Ray& ray, double t_min, double t_max, double time, std::uint64_t ray_key,
                 Hit& hit) const;

  const std::vector<Primitive>& primitives() const { return prims_; }
  Eigen::Vector2d min() const { return min_; }
  Eigen::Vector2d max() const { return max_; }

 private:
  std::vector<Primitive> prims_;
  std::vector<std::uint32_t> dynamic_;  // moving primitives: tested for every ray
  double cell_ = 4.0;
  Eigen::Vector2d min_ = Eigen::Vector2d::Zero(), max_ = Eigen::Vector2d::Zero();
  int nx_ = 0, ny_ = 0;
  std::vector<std::uint32_t> cell_start_;  // CSR layout of cell -> primitive indices
  std::vector<std::uint32_t> cell_items_;
};

}  // namespace sscreg::sim
