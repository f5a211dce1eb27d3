#pragma once
/// \file The point cloud model: a double-precision origin plus float32 local coordinates,
/// with the per-point attributes of LAS carried through untouched (DESIGN.md "Coordinates").

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sscreg::cloud {

/// Bit set naming the optional per-point attributes a cloud carries.
enum Attr : std::uint32_t {
  kNone = 0,
  kGpsTime = 1u << 0,         ///< GPS time, seconds (week or adjusted standard, as the file has it)
  kIntensity = 1u << 1,       ///< LAS intensity
  kReturns = 1u << 2,         ///< return number and number of returns
  kClassification = 1u << 3,  ///< ASPRS classification code (0..255)
  kFlags = 1u << 4,           ///< class flags, scanner channel, scan direction, edge of flight line
  kScanAngle = 1u << 5,       ///< scan angle, degrees
  kUserData = 1u << 6,        ///< LAS user data byte
  kPointSourceId = 1u << 7,   ///< LAS point source id
  kRgb = 1u << 8,             ///< red, green, blue (16 bit each)
  kNir = 1u << 9,             ///< near infrared (16 bit)
  kWavePacket = 1u << 10,     ///< LAS waveform packet descriptor (29 raw bytes)
  kNormal = 1u << 11,         ///< unit normal (float, from PLY/PCD/CSV inputs)
  kExtraBytes = 1u << 12,     ///< LAS extra bytes (raw, per-point fixed size)
  kScalars = 1u << 13,        ///< named scalar columns of generic formats (PLY/PCD/text)
};
using AttrSet = std::uint32_t;

/// Names of the attributes in `set`, in bit order ("gps_time", "intensity", ...).
std::vector<std::string> attr_names(AttrSet set);

/// Layout of Cloud::returns (as in LAS point formats 6-10, byte 14).
inline std::uint8_t pack_returns(unsigned return_number, unsigned number_of_returns) {
  return static_cast<std::uint8_t>((return_number & 0x0F) | ((number_of_returns & 0x0F) << 4));
}
inline unsigned return_number(std::uint8_t returns) { return returns & 0x0F; }
inline unsigned number_of_returns(std::uint8_t returns) { return returns >> 4; }

/// Bits of Cloud::flags (as in LAS point formats 6-10, byte 15).
enum FlagBits : std::uint8_t {
  kFlagSynthetic = 1u << 0,
  kFlagKeyPoint = 1u << 1,
  kFlagWithheld = 1u << 2,
  kFlagOverlap = 1u << 3,
  kFlagScannerChannelMask = 3u << 4,  ///< two bits: scanner channel 0..3
  kFlagScanDirection = 1u << 6,
  kFlagEdgeOfFlightLine = 1u << 7,
};

/// Axis-aligned box in absolute (double) coordinates; empty until a point is added.
struct Box {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());

  bool empty() const { return !(min.x() <= max.x()); }
  void add(const Eigen::Vector3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  void add(const Box& b) {
    if (b.empty()) return;
    add(b.min);
    add(b.max);
  }
  Eigen::Vector3d center() const { return 0.5 * (min + max); }
  Eigen::Vector3d extent() const { return max - min; }
};

/// A block of points. Coordinates are float32 relative to a double `origin`, so values at
/// UTM magnitudes (x ~ 7e5, y ~ 5e6) keep sub-millimetre resolution within several km of
/// the origin. Optional attributes are parallel arrays that are either empty (absent) or
/// exactly size() long; `attrs` says which are present.
///
/// Threading: a plain value type; no internal synchronisation.
struct Cloud {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< absolute position of local (0,0,0), m
  std::vector<Eigen::Vector3f> xyz;                  ///< local coordinates, m
  AttrSet attrs = kNone;                             ///< which of the arrays below are present

  std::vector<double> gps_time;           ///< s
  std::vector<std::uint16_t> intensity;
  std::vector<std::uint8_t> returns;      ///< see pack_returns()
  std::vector<std::uint8_t> classification;
  std::vector<std::uint8_t> flags;        ///< see FlagBits
  std::vector<float> scan_angle_deg;      ///< degrees
  std::vector<std::uint8_t> user_data;
  std::vector<std::uint16_t> point_source_id;
  std::vector<std::array<std::uint16_t, 3>> rgb;
  std::vector<std::uint16_t> nir;
  std::vector<std::array<std::uint8_t, 29>> wave_packet;
  std::vector<Eigen::Vector3f> normal;
  std::uint16_t extra_bytes_per_point = 0;  ///< size of each point's record in `extra_bytes`
  std::vector<std::uint8_t> extra_bytes;    ///< size() * extra_bytes_per_point raw bytes
  std::vector<std::string> scalar_names;    ///< names of the generic scalar columns
  std::vector<std::vector<double>> scalars; ///< one array per name, size() long each

  std::size_t size() const { return xyz.size(); }
  bool empty() const { return xyz.empty(); }
  bool has(Attr a) const { return (attrs & a) != 0; }

  /// Absolute coordinates of point i (double).
  Eigen::Vector3d absolute(std::size_t i) const { return origin + xyz[i].cast<double>(); }

  /// Declares the attribute set and sizes every present array to n points (new entries
  /// zero); absent arrays are released. Extra byte size and scalar names are kept.
  void resize(std::size_t n, AttrSet set);
  void resize(std::size_t n) { resize(n, attrs); }
  void reserve(std::size_t n);
  void clear() { resize(0); }

  /// Appends point i of `other` (same attribute set and extra byte size required;
  /// coordinates are re-expressed relative to this cloud's origin).
  void push_back_from(const Cloud& other, std::size_t i);

  /// Appends all points of `other` (see push_back_from).
  void append(const Cloud& other);

  /// Bounds of the points in absolute coordinates.
  Box bounds() const;

  /// Moves the origin to `new_origin` without changing absolute positions.
  void rebase(const Eigen::Vector3d& new_origin);

  /// True when the arrays agree with `attrs` and size(); for checks at boundaries.
  bool consistent() const;
};

/// Rigid (or affine) transform of absolute coordinates, 4x4 double.
using Transform = Eigen::Matrix4d;

/// Applies T (absolute source -> absolute target) to every point, in double precision:
/// p' = R (origin + local) + t. The origin moves to T(origin) rounded to whole metres so
/// the local coordinates stay small. Normals are rotated.
void transform_cloud(Cloud& cloud, const Transform& T);

/// Local points where a transform of the same local frame puts them (float, as the local
/// coordinates are).
std::vector<Eigen::Vector3f> placed_by(const Transform& T_local, const std::vector<Eigen::Vector3f>& local);

/// Picks an origin for data spanning `bounds`: the centre rounded to whole metres
/// (zero for an empty box).
Eigen::Vector3d origin_for(const Box& bounds);
/// The same for data known only by one point (a reader's first): the point rounded to whole metres.
Eigen::Vector3d origin_for(const Eigen::Vector3d& point);

/// A transform between frames whose zero is at `origin` (T_local) as the same motion in
/// absolute coordinates: Shift(origin) T_local Shift(-origin); and back.
Transform local_to_absolute(const Transform& T_local, const Eigen::Vector3d& origin);
Transform absolute_to_local(const Transform& T_abs, const Eigen::Vector3d& origin);

/// Row-major 16 doubles of T (the report's and the API's layout).
std::array<double, 16> to_row_major(const Transform& T);
Transform from_row_major(const std::array<double, 16>& m);

}  // namespace sscreg::cloud
