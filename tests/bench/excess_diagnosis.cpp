// Where a fragment's error above its floor comes from (issue: registration, accuracy
// target). For each fragment of a registration report on a simulated drive:
//   floor      RMS of the best rigid transform for its static points (sscreg evaluate's);
//   report     the excess of the report's transform;
//   perfect    PV-GICP from identity against a perfect reference: the true positions of the
//              fragment's own points (same sampling, no noise, no occlusion difference);
//   static     PV-GICP from identity against the real reference with the fragment reduced
//              to its truly static points (cars, pedestrians, vegetation removed by the truth);
//   all        PV-GICP from identity against the real reference on all its points (the report's
//              fit from another start: with gicp.to_fixed_point the two agree).
// Each PV-GICP with a pose that drifts in time, as the pipeline fits it. With --fixed-point every
// fit runs to its fixed point (gicp.to_fixed_point; pass a report made with it): the columns then
// differ by their cause, not by where a creep was stopped.
// Each with the pose difference to the floor's transform at the points' centroid, split
// along the fragment's main horizontal axis (along), across it and vertically, and the
// rotation difference. Usage: bench_excess_diagnosis SIMDIR REPORT.json [--fixed-point]
#include <cmath>
#include <cstdio>
#include <fstream>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "core/cloud/cloud.hpp"
#include "core/fine/gicp.hpp"
#include "core/fine/pv_gicp.hpp"
#include "core/io/point_io.hpp"
#include "core/preprocess/voxel_grid.hpp"
#include "core/reference/reference_index.hpp"
using namespace sscreg;

namespace {
bool static_label(std::uint8_t asprs) { return asprs == 2 || asprs == 6 || asprs == 11; }
}  // namespace

int main(int argc, char** argv) {
  const bool fixed_point = argc == 4 && std::string(argv[3]) == "--fixed-point";
  if (argc != 3 && !fixed_point) {
    std::fprintf(stderr, "usage: bench_excess_diagnosis SIMDIR REPORT.json [--fixed-point]\n");
    return 2;
  }
  fine::PvGicpOptions fit;
  fit.gicp.to_fixed_point = fixed_point;
  const std::string sim = argv[1];
  const nlohmann::json rep = nlohmann::json::parse(std::ifstream(argv[2]));
  auto origin = reference::ReferenceIndex::origin_for_files({sim + "/reference.las"});
  auto ref = reference::ReferenceIndex::build({sim + "/reference.las"}, *origin);
  auto rec = io::read_cloud(sim + "/source.las");
  auto tru = io::read_cloud(sim + "/truth.las");
  if (!origin || !ref || !rec || !tru) {
    std::fprintf(stderr, "cannot read %s\n", sim.c_str());
    return 1;
  }
  const Eigen::Vector3d o = (*ref)->origin();
  std::printf("%5s %6s %7s | %-34s | %-34s | %-34s | %-34s\n", "frag", "secs", "floor", "report: excess (along/across/up, deg)",
              "perfect reference", "real reference, static points only", "real reference, all points");
  double sums[4] = {0, 0, 0, 0};
  int n = 0;
  for (const auto& f : rep["fragments"]) {
    const double t0 = f["gps_time"][0], t1 = f["gps_time"][1];
    std::vector<Eigen::Vector3f> all, all_true, stat;
    std::vector<double> all_t, stat_t;
    std::vector<Eigen::Vector3d> a, b;  // static points: recorded, true (for the floor)
    for (std::size_t i = 0; i < rec->size(); ++i) {
      if (rec->gps_time[i] < t0 || rec->gps_time[i] >= t1) continue;
      const Eigen::Vector3d p = rec->absolute(i) - o, q = tru->absolute(i) - o;
      all.push_back(p.cast<float>());
      all_t.push_back(rec->gps_time[i]);
      all_true.push_back(q.cast<float>());
      if (!static_label(tru->classification[i])) continue;
      stat.push_back(p.cast<float>());
      stat_t.push_back(rec->gps_time[i]);
      a.push_back(p);
      b.push_back(q);
    }
    if (a.size() < 100) continue;
    Eigen::Matrix3Xd A(3, a.size()), B(3, b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      A.col(static_cast<Eigen::Index>(i)) = a[i];
      B.col(static_cast<Eigen::Index>(i)) = b[i];
    }
    const Eigen::Matrix4d best = Eigen::umeyama(A, B, false);
    const Eigen::Vector3d c = A.rowwise().mean();
    Eigen::Matrix2d C2 = Eigen::Matrix2d::Zero();
    for (const auto& p : a) C2 += (p - c).head<2>() * (p - c).head<2>().transpose();
    const Eigen::Vector2d ax = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(C2).eigenvectors().col(1);
    const Eigen::Vector3d along(ax.x(), ax.y(), 0), across(-ax.y(), ax.x(), 0);
    auto rms = [&](const Eigen::Matrix4d& X) {
      double e = 0;
      for (std::size_t i = 0; i < a.size(); ++i) e += ((X * a[i].homogeneous()).head<3>() - b[i]).squaredNorm();
      return std::sqrt(e / static_cast<double>(a.size()));
    };
    const double fl = rms(best);
    auto describe = [&](const Eigen::Matrix4d& X, double& excess) {
      excess = rms(X) - fl;
      const Eigen::Vector3d d = (X * c.homogeneous()).head<3>() - (best * c.homogeneous()).head<3>();
      const double deg = Eigen::AngleAxisd(Eigen::Matrix3d((X * best.inverse()).topLeftCorner<3, 3>())).angle() * 180.0 / M_PI;
      char buf[96];
      std::snprintf(buf, sizeof buf, "%5.1f mm (%5.1f %5.1f %5.1f, %.3f)", 1e3 * excess, 1e3 * d.dot(along), 1e3 * d.dot(across),
                    1e3 * d.z(), deg);
      return std::string(buf);
    };
    std::array<double, 16> m{};
    for (std::size_t k = 0; k < 16; ++k) m[k] = f["transform"][k];
    const Eigen::Matrix4d ours = cloud::absolute_to_local(cloud::from_row_major(m), o);
    // The perfect reference: the fragment's own true positions at the working resolution.
    const auto perfect = preprocess::voxel_centroids(all_true, 0.05);
    fine::KdTree pt(perfect);
    std::vector<Eigen::Vector3f> pn;
    std::vector<Eigen::Matrix3f> pc;
    fine::estimate_normals_and_covariances(perfect, pt, {}, pn, pc);
    const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
    const auto rp = fine::pv_gicp(all, perfect, pn, I, fit, &pc, &all_t);
    const auto rs = fine::pv_gicp(stat, (*ref)->points(), (*ref)->normals(), I, fit, &(*ref)->covariances(), &stat_t, &(*ref)->tree());
    const auto ra = fine::pv_gicp(all, (*ref)->points(), (*ref)->normals(), I, fit, &(*ref)->covariances(), &all_t, &(*ref)->tree());
    double e[4];
    const std::string s0 = describe(ours, e[0]), s1 = describe(rp.gicp.T_target_source, e[1]), s2 = describe(rs.gicp.T_target_source, e[2]),
                      s3 = describe(ra.gicp.T_target_source, e[3]);
    std::printf("%5d %6.1f %5.1fmm | %-34s | %-34s | %-34s | %-34s\n", f["index"].get<int>(), t1 - t0, 1e3 * fl, s0.c_str(), s1.c_str(),
                s2.c_str(), s3.c_str());
    for (int k = 0; k < 4; ++k) sums[k] += e[k];
    ++n;
  }
  if (n)
    std::printf("mean excess: report %.1f mm, perfect reference %.1f mm, static points only %.1f mm, all points %.1f mm (%d fragments)\n",
                1e3 * sums[0] / n, 1e3 * sums[1] / n, 1e3 * sums[2] / n, 1e3 * sums[3] / n, n);
  return 0;
}
