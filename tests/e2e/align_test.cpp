// sscreg align on the real scan pairs with reference transforms (shared/data/real): from
// identity, within 5 cm and 0.5 deg of the given transform.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <fstream>
#include <sstream>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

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

Eigen::Matrix4d run_align(const std::string& a, const std::string& b) {
  sscreg::test::TempDir tmp;
  const std::string cmd = std::string(SSCREG_CLI) + " align --source " + a + " --target " + b + " > " + tmp.path("out");
  const int status = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;
  const auto j = nlohmann::json::parse(sscreg::test::read_file(tmp.path("out")));
  Eigen::Matrix4d T;
  for (int k = 0; k < 16; ++k) T(k / 4, k % 4) = j["transform"][static_cast<std::size_t>(k)].get<double>();
  return T;
}

void expect_near(const Eigen::Matrix4d& T, const Eigen::Matrix4d& G) {
  const Eigen::Matrix4d D = G.inverse() * T;
  const double deg = Eigen::AngleAxisd(Eigen::Matrix3d(D.topLeftCorner<3, 3>())).angle() * 180.0 / M_PI;
  const Eigen::Vector3d t = D.topRightCorner<3, 1>();
  EXPECT_LT(deg, 0.5);
  EXPECT_LT(t.norm(), 0.05);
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

}  // namespace
