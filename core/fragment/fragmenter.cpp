#include "core/fragment/fragmenter.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "core/preprocess/voxel_grid.hpp"

namespace sscreg::fragment {

namespace {

// Distance travelled between two keys along a polyline of (key, position) samples.
class Path {
 public:
  void add(double key, const Eigen::Vector3d& p) { samples_.push_back({key, p}); }
  double length(double k0, double k1) const {
    double len = 0.0;
    const Eigen::Vector3d* prev = nullptr;
    for (const auto& [k, p] : samples_) {
      if (k < k0 || k >= k1) continue;
      if (prev) len += (p - *prev).head<2>().norm();
      prev = &p;
    }
    return len;
  }
  /// The spans over which the path moved slower than `max_speed` (m per unit of key: s) for at
  /// least `min_span`, with the heading of each (Stand): the horizontal direction of the last 10 m
  /// travelled before it (within 10 s), else of the first 10 m after; a span without 0.5 m of
  /// travel either side has none and is left out. Two spans less than `min_span` apart are one.
  /// Keys ascending.
  std::vector<Stand> stands(double max_speed, double min_span) const {
    std::vector<Stand> out;
    const auto& s = samples_;
    auto slow = [&](std::size_t a) {
      const double dk = s[a + 1].first - s[a].first;
      return dk > 0 && (s[a + 1].second - s[a].second).head<2>().norm() < max_speed * dk;
    };
    for (std::size_t i = 0; i + 1 < s.size();) {
      if (!slow(i)) {
        ++i;
        continue;
      }
      std::size_t j = i;  // samples i..j stand
      while (j + 1 < s.size() && slow(j)) ++j;
      if (s[j].first - s[i].first >= min_span) {
        // The last 10 m before (within 10 s; a trajectory's few metres would do, a path of point
        // centroids needs the distance to point along the street).
        auto far = [](const Eigen::Vector3d& p, const Eigen::Vector3d& q) { return (p - q).head<2>().norm() >= 10.0; };
        std::size_t b = i, e = j;
        while (b > 0 && s[b - 1].first >= s[i].first - 10.0 && !far(s[b].second, s[i].second)) --b;
        while (e + 1 < s.size() && s[e + 1].first <= s[j].first + 10.0 && !far(s[e].second, s[j].second)) ++e;
        Eigen::Vector2d d = (s[i].second - s[b].second).head<2>();
        if (d.norm() < 0.5) d = (s[e].second - s[j].second).head<2>();
        if (!out.empty() && s[i].first - out.back().t_end < min_span) {
          out.back().t_end = s[j].first;  // a stand broken for a moment (a creep, a jittering centroid)
        } else if (d.norm() >= 0.5) {
          d.normalize();
          out.push_back({s[i].first, s[j].first, Eigen::Vector3f(static_cast<float>(d.x()), static_cast<float>(d.y()), 0.0f)});
        }
      }
      i = j;
    }
    return out;
  }

 private:
  std::vector<std::pair<double, Eigen::Vector3d>> samples_;
};

// `next` (the frames right after `prev`) becomes part of `prev`; `why` goes to its log.
void merge_into(Fragment& prev, const Fragment& next, std::string why) {
  prev.log.push_back(std::move(why));
  prev.t_end = next.t_end;
  prev.frames += next.frames;
  prev.trajectory_length_m += next.trajectory_length_m;
  prev.indices.insert(prev.indices.end(), next.indices.begin(), next.indices.end());
}

}  // namespace

Result<std::vector<Fragment>> fragment_drive(const cloud::Cloud& drive, const io::Trajectory* trajectory,
                                             const FragmenterOptions& opts) {
  const std::size_t n = drive.size();
  if (n == 0) return invalid_argument("cannot fragment an empty drive");
  const bool by_time = drive.has(cloud::kGpsTime);
  // The ordering key: GPS time, or the position along the main horizontal axis.
  std::vector<double> key(n);
  if (by_time) {
    for (std::size_t i = 0; i < n; ++i) key[i] = drive.gps_time[i];
  } else {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : drive.xyz) mean += p.head<2>().cast<double>();
    mean /= static_cast<double>(n);
    Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
    for (const auto& p : drive.xyz) {
      const Eigen::Vector2d d = p.head<2>().cast<double>() - mean;
      C += d * d.transpose();
    }
    const Eigen::Vector2d axis = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(C).eigenvectors().col(1);
    for (std::size_t i = 0; i < n; ++i) key[i] = (drive.xyz[i].head<2>().cast<double>() - mean).dot(axis);
  }
  std::vector<std::uint32_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<std::uint32_t>(i);
  tbb::parallel_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return key[a] != key[b] ? key[a] < key[b] : a < b;
  });
  const double k_first = key[order.front()], k_last = key[order.back()];

  // Distance travelled: from the trajectory, else from 0.5 s point centroids.
  Path path;
  if (by_time && trajectory && !trajectory->poses.empty()) {
    for (double t = k_first; t <= k_last + 0.1; t += 0.1) path.add(t, trajectory->position_at(t));
  } else if (by_time) {
    std::size_t i = 0;
    while (i < n) {
      const double bin = std::floor((key[order[i]] - k_first) / 0.5);
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      std::size_t m = 0;
      double kmid = 0;
      for (; i < n && std::floor((key[order[i]] - k_first) / 0.5) == bin; ++i, ++m) {
        sum += drive.xyz[order[i]].cast<double>();
        kmid += key[order[i]];
      }
      path.add(kmid / static_cast<double>(m), sum / static_cast<double>(m));
    }
  }

  const bool fixed = opts.mode == FragmenterOptions::Mode::kFixed;
  const double frame = !by_time ? opts.frame_m : (fixed ? opts.fixed_s : opts.frame_s);
  const std::size_t frames = static_cast<std::size_t>(std::floor((k_last - k_first) / frame)) + 1;
  // First sorted position of each frame (frame f covers keys [k_first + f frame, + frame)).
  std::vector<std::size_t> frame_start(frames + 1, n);
  for (std::size_t f = 0, i = 0; f <= frames; ++f) {
    const double k0 = k_first + static_cast<double>(f) * frame;
    while (i < n && key[order[i]] < k0) ++i;
    frame_start[f] = f == frames ? n : i;
  }
  std::vector<double>().swap(key);  // 8 bytes per point no longer needed (10^8 point drives)
  auto k_of = [&](std::size_t f) { return f == frames ? std::nextafter(k_last, INFINITY) : k_first + static_cast<double>(f) * frame; };
  auto length = [&](std::size_t f0, std::size_t f1) {
    return by_time ? path.length(k_of(f0), k_of(f1)) : k_of(f1) - k_of(f0);
  };

  // SSC thins a check's points, and the checks of a growing fragment share frames: each frame
  // is summed voxel by voxel once and a check merges its frames' sums (the same centroids).
  preprocess::VoxelSums lattice;
  const bool thinned_frames = !fixed && lattice.set_lattice(drive.xyz, opts.ssc.voxel_size_m);
  std::vector<std::vector<preprocess::VoxelSums::Voxel>> frame_voxels(thinned_frames ? frames : 0);
  tbb::parallel_for(std::size_t(0), frame_voxels.size(), [&](std::size_t g) {
    frame_voxels[g] = lattice.sum(drive.xyz, frame_start[g], frame_start[g + 1], order.data(), static_cast<std::uint32_t>(g), false);
  });
  auto thinned = [&](std::size_t f0, std::size_t f1) {
    std::vector<preprocess::VoxelSums::Voxel> v;
    for (std::size_t g = f0; g < f1; ++g) v.insert(v.end(), frame_voxels[g].begin(), frame_voxels[g].end());
    return preprocess::VoxelSums::centroids(std::move(v));
  };

  std::vector<Fragment> out;
  std::size_t f = 0;
  // A frame without points is a recording gap (the scanner paused): no fragment spans one, since
  // nothing says how the drift went meanwhile. It is not a stop either.
  auto empty = [&](std::size_t g) { return by_time && frame_start[g] == frame_start[g + 1]; };
  auto stationary = [&](std::size_t g) { return by_time && !empty(g) && length(g, g + 1) < opts.stationary_frame_m; };
  bool after_gap = false;  // the next fragment begins after a gap: nothing joins across it
  while (f < frames) {
    if (empty(f)) {  // (never the first frame: it holds the first point)
      std::size_t run = 0;
      while (f + run < frames && empty(f + run)) ++run;
      Fragment gap;
      gap.t_end = k_of(f + run);
      gap.frames = static_cast<int>(run);
      merge_into(out.back(), gap,
                 fmt::format("frames {}-{} hold no points (a recording gap of {:.0f} s): the fragment ends here, before it",
                             f, f + run - 1, k_of(f + run) - k_of(f)));
      out.back().ends_at_gap = true;
      after_gap = true;
      f += run;
      continue;
    }
    if (!fixed && !out.empty() && !after_gap && opts.stationary_frame_m > 0 && stationary(f)) {
      // A stop would open this fragment: its drift over the stop would be extrapolated from the
      // moving part after it. The fragment before takes the stop and the frame the platform
      // moves off in (its drift then has moving data on both sides of the stop) while it stays
      // within max_stop_join_s; a longer stop is split in half between the two.
      std::size_t run = 0;
      while (f + run < frames && stationary(f + run)) ++run;
      Fragment& prev = out.back();
      std::size_t give = (run + 1) / 2;
      std::string how = "the first half of the stop joined here, the rest opens the next fragment";
      if (f + run < frames && !empty(f + run) && k_of(f + run + 1) - prev.t_begin <= opts.max_stop_join_s + 1e-9) {
        give = run + 1;
        how = "the stop and the frame the platform moves off in joined here";
      } else if (f + run >= frames) {
        give = run;
        how = "the stop ends the drive: joined here";
      } else if (empty(f + run) && k_of(f + run) - prev.t_begin <= opts.max_stop_join_s + 1e-9) {
        give = run;
        how = "the stop ends at a recording gap: joined here";
      }
      while (give > 0 && k_of(f + give) - prev.t_begin > opts.max_duration_s + 1e-9) --give;
      if (give > 0) {
        Fragment stop;
        stop.t_end = k_of(f + give);
        stop.frames = static_cast<int>(give);
        stop.trajectory_length_m = length(f, f + give);
        stop.indices.assign(order.begin() + static_cast<std::ptrdiff_t>(frame_start[f]),
                            order.begin() + static_cast<std::ptrdiff_t>(frame_start[f + give]));
        merge_into(prev, stop,
                   fmt::format("stop: frames {}-{} moved less than {:.1f} m each; {} (frames {}-{})", f, f + run - 1,
                               opts.stationary_frame_m, how, f, f + give - 1));
        f += give;
        if (f >= frames) break;
      }
    }
    Fragment frag;
    std::size_t end = f + 1;
    if (!fixed) {
      while (length(f, end) < opts.min_length_m && end < frames && !empty(end)) {
        frag.log.push_back(fmt::format("trajectory {:.1f} m < {:.1f} m: appended frame {}", length(f, end), opts.min_length_m, end));
        ++end;
      }
      while (true) {
        if (thinned_frames) {
          frag.ssc = semi_sphere_check_thinned(thinned(f, end), frame_start[end] - frame_start[f], opts.ssc);
        } else {
          std::vector<Eigen::Vector3f> pts;
          pts.reserve(frame_start[end] - frame_start[f]);
          for (std::size_t i = frame_start[f]; i < frame_start[end]; ++i) pts.push_back(drive.xyz[order[i]]);
          frag.ssc = semi_sphere_check(pts, opts.ssc);
        }
        frag.ssc_accepted = frag.ssc.accepted;
        if (frag.ssc.accepted) break;
        if (end >= frames) {
          frag.log.push_back(fmt::format("SSC: {}; no frames left", frag.ssc.reason));
          break;
        }
        if (empty(end)) {
          frag.log.push_back(fmt::format("SSC: {}; a recording gap follows (frame {} holds no points)", frag.ssc.reason, end));
          break;
        }
        if (k_of(end + 1) - k_of(f) > opts.max_duration_s + 1e-9 && by_time) {
          frag.log.push_back(fmt::format("SSC: {}; maximum size {:.0f} s reached", frag.ssc.reason, opts.max_duration_s));
          break;
        }
        frag.log.push_back(fmt::format("SSC: {}: appended frame {}", frag.ssc.reason, end));
        ++end;
      }
    }
    frag.t_begin = k_of(f);
    frag.t_end = k_of(end);
    frag.by_distance = !by_time;
    frag.frames = static_cast<int>(end - f);
    frag.trajectory_length_m = length(f, end);
    frag.indices.assign(order.begin() + static_cast<std::ptrdiff_t>(frame_start[f]), order.begin() + static_cast<std::ptrdiff_t>(frame_start[end]));
    // The drive's tail that cannot pass on its own (no frames left, or a recording gap next)
    // joins the previous fragment, unless a gap lies between them.
    const bool cut = end >= frames || empty(end);
    const bool tail = !fixed && !frag.ssc_accepted && cut && !out.empty() && !after_gap && out.back().ssc_accepted;
    if (tail) {
      merge_into(out.back(), frag,
                 fmt::format("tail [{:.1f}, {:.1f}) failed SSC with {} ({}): merged here", frag.t_begin, frag.t_end,
                             end >= frames ? "no frames left" : "a recording gap next", frag.ssc.reason));
    } else {
      out.push_back(std::move(frag));
    }
    after_gap = false;
    f = end;
  }
  // Fixed intervals: a last interval shorter than half the others (the drive's end) joins the
  // one before rather than stand as a fragment of a second or two.
  if (fixed && out.size() >= 2 && out.back().t_end - out.back().t_begin < 0.5 * frame) {
    const Fragment tail = std::move(out.back());
    out.pop_back();
    merge_into(out.back(), tail,
               fmt::format("tail [{:.1f}, {:.1f}) shorter than half an interval: merged here", tail.t_begin, tail.t_end));
  }
  // A fragment holds a stop when a frame inside it is stationary and its first and last frames
  // are not (however it came to hold it: joined by the rule above or grown by SSC).
  if (!fixed && by_time && opts.stationary_frame_m > 0) {
    std::size_t g0 = 0;
    for (auto& fr : out) {
      const std::size_t g1 = g0 + static_cast<std::size_t>(fr.frames);  // its frames [g0, g1)
      if (fr.frames >= 3 && !stationary(g0) && !stationary(g1 - 1))
        for (std::size_t g = g0 + 1; g + 1 < g1; ++g)
          if (stationary(g)) fr.holds_stop = true;
      g0 = g1;
    }
  }
  // Each fragment's stands, cut to its span.
  if (by_time && opts.min_stand_s > 0)
    for (const Stand& st : path.stands(opts.stand_speed_mps, opts.min_stand_s))
      for (auto& fr : out)
        if (st.t_begin < fr.t_end && st.t_end > fr.t_begin)
          fr.stands.push_back({std::max(st.t_begin, fr.t_begin), std::min(st.t_end, fr.t_end), st.heading});
  return out;
}

}  // namespace sscreg::fragment
