// sscreg align on the real scan pairs with reference transforms (shared/data/real): from
// identity, and from an initial offset of 2 m / 10 deg with coarse registration on, within
// 5 cm and 0.5 deg of the given transform.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <fstream>
#include <sstream>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

namespace {

Eigen::Matrix4d parse_matrix(const std::string& text) {
  std::string t = text;
  for (char& c : t)
    if (c == ',') c = ' ';
  std::istringstream in(t);
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) in >> M(r, c);
  return M;
}

struct Aligned {
  Eigen::Matrix4d T;
  nlohmann::json out;
};

Aligned run_align_json(const std::string& a, const std::string& b, const std::string& extra = "") {
  sscreg::test::TempDir tmp;
  const std::string cmd = std::string(SSCREG_CLI) + " align --source " + a + " --target " + b + " " + extra + " > " + tmp.path("out");
  const int status = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;
  const auto j = nlohmann::json::parse(sscreg::test::read_file(tmp.path("out")));
  Eigen::Matrix4d T;
  for (int k = 0; k < 16; ++k) T(k / 4, k % 4) = j["transform"][static_cast<std::size_t>(k)].get<double>();
  return {T, j};
}

Eigen::Matrix4d run_align(const std::string& a, const std::string& b) { return run_align_json(a, b).T; }

void expect_near(const Eigen::Matrix4d& T, const Eigen::Matrix4d& G) {
  const Eigen::Matrix4d D = G.inverse() * T;
  const double deg = Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI;
  const Eigen::Vector3d t = D.topRightCorner<3, 1>();
  EXPECT_LT(deg, 0.5);
  EXPECT_LT(t.norm(), 0.05);
}

// The offset of the second criterion: 10 deg about a tilted axis and 2 m, applied to the
// source scan about its own origin.
Eigen::Matrix4d offset(double deg, double metres) {
  Eigen::Matrix4d P = Eigen::Matrix4d::Identity();
  P.topLeftCorner<3, 3>() = Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d(0.2, 0.1, 1.0).normalized()).toRotationMatrix();
  P.topRightCorner<3, 1>() = Eigen::Vector3d(0.8, -0.6, 0.0) * metres;
  return P;
}

// Writes the source moved by P to a PLY and aligns it with coarse registration on (the
// default): the result must be G P^-1. Returns the align output.
nlohmann::json expect_recovered_from_offset(const std::string& source, const std::string& target, const Eigen::Matrix4d& G,
                                            const Eigen::Matrix4d& P = offset(10.0, 2.0)) {
  sscreg::test::TempDir tmp;
  auto cloud = sscreg::io::read_cloud(source);
  EXPECT_TRUE(cloud.ok()) << cloud.status().message();
  if (!cloud.ok()) return {};
  sscreg::cloud::transform_cloud(*cloud, P);
  EXPECT_TRUE(sscreg::io::write_cloud(tmp.path("moved.ply"), *cloud).ok());
  const Aligned a = run_align_json(tmp.path("moved.ply"), target);
  EXPECT_TRUE(a.out["coarse"]["found"].get<bool>()) << a.out["coarse"].dump();
  const Eigen::Matrix4d D = (G * P.inverse()).inverse() * a.T;
  const Eigen::Matrix3d R = D.topLeftCorner<3, 3>();
  EXPECT_LT(Eigen::AngleAxisd(R).angle() * 180.0 / M_PI, 0.5) << a.out["coarse"].dump();
  const Eigen::Vector3d t = D.topRightCorner<3, 1>();
  EXPECT_LT(t.norm(), 0.05) << a.out["coarse"].dump();
  return a.out;
}

TEST(Align, SmallGicpPair) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  const auto T = run_align(real_data("small_gicp/source.ply"), real_data("small_gicp/target.ply"));
  expect_near(T, parse_matrix(sscreg::test::read_file(real_data("small_gicp/T_target_source.txt"))));
}

TEST(Align, FastGicpPair) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  const auto T = run_align(real_data("fast_gicp/251371071.pcd"), real_data("fast_gicp/251370668.pcd"));
  expect_near(T, parse_matrix(sscreg::test::read_file(real_data("fast_gicp/relative.txt"))));
}

TEST(Align, LibpointmatcherCarPairWithA14DegreeRotation) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  // carCloudList.csv: the row of car_cloud401 is T_400_401 (16 values after the name).
  std::istringstream list(sscreg::test::read_file(real_data("libpointmatcher_car/carCloudList.csv")));
  std::string line, row;
  while (std::getline(list, line))
    if (line.rfind("car_cloud401", 0) == 0) row = line.substr(line.find(',') + 1);
  ASSERT_FALSE(row.empty());
  const auto T = run_align(real_data("libpointmatcher_car/car_cloud401.csv"), real_data("libpointmatcher_car/car_cloud400.csv"));
  expect_near(T, parse_matrix(row));
}

Eigen::Matrix4d car_truth() {
  std::istringstream list(sscreg::test::read_file(sscreg::test::real_data("libpointmatcher_car/carCloudList.csv")));
  std::string line, row;
  while (std::getline(list, line))
    if (line.rfind("car_cloud401", 0) == 0) row = line.substr(line.find(',') + 1);
  return parse_matrix(row);
}

TEST(AlignCoarse, SmallGicpPairFrom2m10deg) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  expect_recovered_from_offset(real_data("small_gicp/source.ply"), real_data("small_gicp/target.ply"),
                               parse_matrix(sscreg::test::read_file(real_data("small_gicp/T_target_source.txt"))));
}

TEST(AlignCoarse, FastGicpPairFrom2m10deg) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  expect_recovered_from_offset(real_data("fast_gicp/251371071.pcd"), real_data("fast_gicp/251370668.pcd"),
                               parse_matrix(sscreg::test::read_file(real_data("fast_gicp/relative.txt"))));
}

TEST(AlignCoarse, CarPairFrom2m10deg) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  expect_recovered_from_offset(real_data("libpointmatcher_car/car_cloud401.csv"), real_data("libpointmatcher_car/car_cloud400.csv"),
                               car_truth());
}

TEST(AlignCoarse, CoarseWinsWhereIdentityCannotConverge) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  // 60 deg and 8 m: GICP from identity falls into a wrong minimum; the coarse pose wins.
  const auto out = expect_recovered_from_offset(real_data("small_gicp/source.ply"), real_data("small_gicp/target.ply"),
                                                parse_matrix(sscreg::test::read_file(real_data("small_gicp/T_target_source.txt"))),
                                                offset(60.0, 8.0));
  EXPECT_EQ(out["coarse"]["chosen"], "coarse") << out["coarse"].dump();
}

TEST(AlignCoarse, IdentityKeptWhenTheScansAreAlreadyAligned) {
  SSCREG_REQUIRE_REAL_DATA();
  using sscreg::test::real_data;
  // The small_gicp source moved by its own reference transform sits on the target: coarse
  // must not displace it, whatever its own pose.
  sscreg::test::TempDir tmp;
  auto cloud = sscreg::io::read_cloud(real_data("small_gicp/source.ply"));
  ASSERT_TRUE(cloud.ok());
  sscreg::cloud::transform_cloud(*cloud, parse_matrix(sscreg::test::read_file(real_data("small_gicp/T_target_source.txt"))));
  ASSERT_TRUE(sscreg::io::write_cloud(tmp.path("aligned.ply"), *cloud).ok());
  const Aligned a = run_align_json(tmp.path("aligned.ply"), real_data("small_gicp/target.ply"));
  EXPECT_EQ(a.out["coarse"]["chosen"], "identity") << a.out["coarse"].dump();
  expect_near(a.T, Eigen::Matrix4d::Identity());
}

}  // namespace

namespace {

TEST(AlignInput, TooFewPointsAreRefusedNamingTheFileNotAnsweredWithTheIdentity) {
  // An empty export or a single point has no pose to find: exit 3 with the file and the counts.
  // (align printed the identity with converged false and exit 0.) Also: a pair that aligns says
  // why its fit stopped.
  sscreg::test::TempDir tmp;
  std::ofstream(tmp.path("empty.csv")) << "x,y,z\n";
  std::ofstream(tmp.path("one.csv")) << "x,y,z\n1,2,3\n";
  {
    std::ofstream plane(tmp.path("plane.csv"));
    plane << "x,y,z\n";
    for (int i = 0; i < 100; ++i)
      for (int j = 0; j < 100; ++j) plane << 0.1 * i << "," << 0.1 * j << "," << 0.01 * ((i * 7 + j * 3) % 5) << "\n";
  }
  for (const char* bad : {"empty.csv", "one.csv"}) {
    for (const bool as_source : {true, false}) {
      const std::string src = tmp.path(as_source ? bad : "plane.csv"), tgt = tmp.path(as_source ? "plane.csv" : bad);
      const std::string cmd = std::string(SSCREG_CLI) + " align --source " + src + " --target " + tgt + " > " + tmp.path("out") +
                              " 2> " + tmp.path("err");
      const int status = std::system(cmd.c_str());
      EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 3) << cmd;
      const std::string err = sscreg::test::read_file(tmp.path("err"));
      EXPECT_NE(err.find(tmp.path(bad) + ": " + (std::string(bad) == "one.csv" ? "1 points" : "0 points")), std::string::npos) << err;
      EXPECT_NE(err.find("aligning needs at least 6"), std::string::npos) << err;
      EXPECT_TRUE(sscreg::test::read_file(tmp.path("out")).empty());
    }
  }
  const Aligned ok = run_align_json(tmp.path("plane.csv"), tmp.path("plane.csv"), "--coarse off");
  EXPECT_FALSE(ok.out["stop_reason"].get<std::string>().empty()) << ok.out.dump();
}

}  // namespace
