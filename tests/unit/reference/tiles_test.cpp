// The tiled reference against the whole one: the same working points and normals around a
// drive (seams included), tiles held within the memory budget and read again on demand,
// stale and damaged tile caches, and a registration that does not notice the tiling.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/fine/kdtree.hpp"
#include "core/io/point_io.hpp"
#include "core/pipeline/register.hpp"
#include "core/reference/reference_index.hpp"
#include "core/sim/urban_drive.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg::reference {
namespace {

class Tiles : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 4), dir_->path("sim")).ok());
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string sim(const std::string& f) { return dir_->path("sim") + "/" + f; }
  static TileOptions small_tiles(std::uint64_t budget = 1ull << 30) {
    TileOptions t;
    t.tile_size_m = 40;
    t.margin_m = 10;
    t.memory_budget_bytes = budget;
    return t;
  }
  static test::TempDir* dir_;
  test::TempDir tmp_;
};
test::TempDir* Tiles::dir_ = nullptr;

TEST_F(Tiles, AroundADriveTheTiledIndexHasTheWholeIndexsPointsAndNormals) {
  const std::vector<std::string> files{sim("reference.las")};
  auto origin = ReferenceIndex::origin_for_files(files);
  ASSERT_TRUE(origin.ok());
  auto whole = ReferenceIndex::build(files, *origin);
  ASSERT_TRUE(whole.ok()) << whole.status().to_string();
  auto tiled = ReferenceIndex::open_tiled(tmp_.path("ref.tiles"), files, {}, small_tiles());
  ASSERT_TRUE(tiled.ok()) << tiled.status().to_string();
  EXPECT_TRUE((*tiled)->tiled());
  EXPECT_FALSE((*tiled)->from_cache());
  EXPECT_GT((*tiled)->tile_stats().tiles, 12u);
  EXPECT_EQ((*tiled)->tile_stats().loaded, 0u) << "nothing is loaded before a job asks";
  // Every working point of the whole index is in exactly one tile.
  EXPECT_EQ((*tiled)->working_points(), (*whole)->points().size());
  EXPECT_EQ((*tiled)->input_points(), (*whole)->input_points());

  auto drive = io::read_cloud(sim("source.las"));
  ASSERT_TRUE(drive.ok());
  const cloud::Box box = drive->bounds();
  auto job = (*tiled)->for_drive(box);
  ASSERT_TRUE(job.ok()) << job.status().to_string();
  EXPECT_FALSE((*job)->tiled());
  EXPECT_GT((*tiled)->tile_stats().loaded, 4u);
  // The same points and normals (the lattice is the absolute one; normals see across seams).
  const auto& W = **whole;
  const auto& J = **job;
  const Eigen::Vector3f shift = (J.origin() - W.origin()).cast<float>();
  // (A point within float rounding of a voxel face may fall into the other voxel in the
  // other frame: a handful of centroids move.)
  std::size_t checked = 0, twins = 0, same_normal = 0;
  for (std::size_t i = 0; i < J.points().size(); i += 7) {
    const Eigen::Vector3f q = J.points()[i] + shift;
    std::uint32_t nn = 0;
    float d2 = 0;
    ++checked;
    if (!W.tree().nearest(q, 1e-6f, nn, d2)) continue;
    ++twins;
    if (std::abs(J.normals()[i].dot(W.normals()[nn])) > std::cos(2.0f * 3.14159265f / 180.0f)) ++same_normal;
  }
  EXPECT_GT(checked, 1000u);
  EXPECT_GT(static_cast<double>(twins) / static_cast<double>(checked), 0.999) << twins << " of " << checked;
  EXPECT_GT(static_cast<double>(same_normal) / static_cast<double>(twins), 0.995) << same_normal << " of " << twins;
  // The next drive on the same tiles gets the same index (no second assembly); one on other
  // tiles gets its own.
  auto same = (*tiled)->for_drive(box);
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->get(), job->get());
  cloud::Box corner;
  corner.add((*tiled)->bounds().min);
  corner.add((*tiled)->bounds().min + Eigen::Vector3d(5, 5, 5));
  auto other = (*tiled)->for_drive(corner);
  ASSERT_TRUE(other.ok()) << other.status().to_string();
  EXPECT_NE(other->get(), job->get());
  EXPECT_LT((*other)->points().size(), J.points().size());
  // Reopening reads the cache instead of building it.
  auto again = ReferenceIndex::open_tiled(tmp_.path("ref.tiles"), files, {}, small_tiles());
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE((*again)->from_cache());
  // A drive nowhere near the reference is refused with both extents named.
  cloud::Box far;
  far.add(box.min + Eigen::Vector3d(5000, 0, 0));
  far.add(box.max + Eigen::Vector3d(5000, 0, 0));
  auto none = (*tiled)->for_drive(far);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), Code::kInvalidArgument);
  EXPECT_NE(none.status().message().find("from every reference tile"), std::string::npos);
}

TEST_F(Tiles, TilesStayWithinTheBudgetAndComeBackFromTheCacheOnDemand) {
  const std::vector<std::string> files{sim("reference.las")};
  ASSERT_TRUE(TileStore::build(files, tmp_.path("ref.tiles"), {}, small_tiles()).ok());
  auto probe = TileStore::open(tmp_.path("ref.tiles"), files, {}, small_tiles());
  ASSERT_TRUE(probe.ok());
  // Four tiles of similar size (the biggest under twice the smallest), and a budget of the
  // biggest: any one of them fits, never two.
  std::vector<std::pair<std::uint64_t, Eigen::Vector3d>> by_size;
  {
    auto all = (*probe)->acquire((*probe)->bounds());
    ASSERT_TRUE(all.ok());
    for (const auto& t : *all) by_size.emplace_back(t->memory_bytes(), t->origin);
  }
  std::sort(by_size.begin(), by_size.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::size_t w = by_size.size();
  for (std::size_t i = 0; i + 4 <= by_size.size(); ++i)
    if (by_size[i + 3].first * 10 < by_size[i].first * 19) w = i;
  ASSERT_LT(w, by_size.size()) << "no four tiles of similar size";
  std::vector<Eigen::Vector3d> centres;
  for (std::size_t i = 0; i < 4; ++i) centres.push_back(by_size[w + i].second);
  const std::uint64_t budget = by_size[w + 3].first;
  auto store = TileStore::open(tmp_.path("ref.tiles"), files, {}, small_tiles(budget));
  ASSERT_TRUE(store.ok());
  const cloud::Box b = (*store)->bounds();
  auto square = [&](std::size_t i) {
    cloud::Box s;
    s.add(centres[i] - Eigen::Vector3d(1, 1, 1));
    s.add(centres[i] + Eigen::Vector3d(1, 1, 1));
    return s;
  };
  std::uint64_t loads = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    auto got = (*store)->acquire(square(i));
    ASSERT_TRUE(got.ok());
    ASSERT_EQ(got->size(), 1u);
    ++loads;
    const TileStats s = (*store)->stats();
    EXPECT_LE(s.memory_bytes, budget) << "after " << loads << " tiles";
    EXPECT_EQ(s.loads, loads);
  }
  const TileStats s = (*store)->stats();
  EXPECT_EQ(s.evictions, 3u);
  EXPECT_EQ(s.loaded, 1u);
  // The last tile is still in memory (a hit); the first was dropped and is read again.
  ASSERT_TRUE((*store)->acquire(square(3)).ok());
  EXPECT_EQ((*store)->stats().hits, 1u);
  auto first = (*store)->acquire(square(0));
  ASSERT_TRUE(first.ok());
  EXPECT_EQ((*store)->stats().loads, loads + 1);
  // A tile a job holds is never dropped, even over the budget.
  auto held = (*store)->acquire(b);
  ASSERT_TRUE(held.ok());
  EXPECT_EQ((*store)->stats().loaded, held->size());
  EXPECT_GT((*store)->stats().memory_bytes, budget);
  held->clear();
  first->clear();
  ASSERT_TRUE((*store)->acquire(square(2)).ok());
  EXPECT_LE((*store)->stats().memory_bytes, budget) << "released tiles are dropped at the next request";
}

TEST_F(Tiles, StaleCachesAreRebuiltAndDamagedOnesRefused) {
  const std::string ref = tmp_.path("reference.las");
  std::filesystem::copy_file(sim("reference.las"), ref);
  const std::vector<std::string> files{ref};
  ASSERT_TRUE(TileStore::build(files, tmp_.path("ref.tiles"), {}, small_tiles()).ok());
  EXPECT_TRUE(TileStore::open(tmp_.path("ref.tiles"), files, {}, small_tiles()).ok());
  TileOptions other = small_tiles();
  other.tile_size_m = 60;
  EXPECT_EQ(TileStore::open(tmp_.path("ref.tiles"), files, {}, other).status().code(), Code::kFailedPrecondition);
  // Covariances regularised differently are not the cached ones (whole index and tiles alike).
  ReferenceOptions flatter;
  flatter.plane_epsilon = 1e-4;
  EXPECT_EQ(TileStore::open(tmp_.path("ref.tiles"), files, flatter, small_tiles()).status().code(), Code::kFailedPrecondition);
  {
    auto origin = ReferenceIndex::origin_for_files(files);
    ASSERT_TRUE(origin.ok());
    auto whole = ReferenceIndex::build(files, *origin);
    ASSERT_TRUE(whole.ok());
    ASSERT_TRUE((*whole)->save_cache(tmp_.path("ref.cache")).ok());
    EXPECT_TRUE(ReferenceIndex::load_cache(tmp_.path("ref.cache"), files).ok());
    EXPECT_EQ(ReferenceIndex::load_cache(tmp_.path("ref.cache"), files, flatter).status().code(), Code::kFailedPrecondition);
  }
  std::filesystem::last_write_time(ref, std::filesystem::last_write_time(ref) + std::chrono::seconds(5));
  EXPECT_EQ(TileStore::open(tmp_.path("ref.tiles"), files, {}, small_tiles()).status().code(), Code::kFailedPrecondition);
  auto rebuilt = ReferenceIndex::open_tiled(tmp_.path("ref.tiles"), files, {}, small_tiles());
  ASSERT_TRUE(rebuilt.ok()) << rebuilt.status().to_string();
  EXPECT_FALSE((*rebuilt)->from_cache());
  // Damage: a truncated cache.
  std::string bytes = test::read_file(tmp_.path("ref.tiles"));
  test::write_file(tmp_.path("cut.tiles"), bytes.substr(0, bytes.size() / 2));
  auto cut = TileStore::open(tmp_.path("cut.tiles"), files, {}, small_tiles());
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().code(), Code::kDataLoss) << cut.status().to_string();
  EXPECT_NE(cut.status().message().find("cut.tiles"), std::string::npos);
  EXPECT_EQ(TileStore::open(tmp_.path("none.tiles"), files, {}, small_tiles()).status().code(), Code::kNotFound);
}

TEST_F(Tiles, RegistrationAgainstTheTiledReferenceMatchesTheWholeOne) {
  const std::vector<std::string> files{sim("reference.las")};
  pipeline::RegisterOptions opts;
  opts.fragmenter.max_duration_s = 20.0;
  opts.write_cloud = false;
  auto run = [&](std::shared_ptr<const ReferenceIndex> ref, const std::string& out) {
    pipeline::RegisterInput in{sim("source.las"), files, sim("trajectory.csv"), tmp_.path(out), ref};
    return pipeline::register_drive(in, opts);
  };
  auto origin = ReferenceIndex::origin_for_files(files);
  ASSERT_TRUE(origin.ok());
  auto whole = ReferenceIndex::build(files, *origin);
  auto tiled = ReferenceIndex::open_tiled(tmp_.path("ref.tiles"), files, {}, small_tiles());
  ASSERT_TRUE(whole.ok() && tiled.ok());
  auto a = run(*whole, "whole");
  auto b = run(*tiled, "tiled");
  ASSERT_TRUE(a.ok()) << a.status().to_string();
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  ASSERT_EQ((*a)["fragments"].size(), (*b)["fragments"].size());
  for (std::size_t k = 0; k < (*a)["fragments"].size(); ++k) {
    const auto& fa = (*a)["fragments"][k];
    const auto& fb = (*b)["fragments"][k];
    EXPECT_EQ(fa["status"], fb["status"]);
    // Absolute 4x4 transforms (row-major): the translation of the fragment centre agrees.
    Eigen::Matrix4d ta, tb;
    for (int i = 0; i < 16; ++i) {
      ta(i / 4, i % 4) = fa["transform"][static_cast<std::size_t>(i)].get<double>();
      tb(i / 4, i % 4) = fb["transform"][static_cast<std::size_t>(i)].get<double>();
    }
    // A point of the fragment's path (x, y) at the reference's mean height.
    const auto& path = fa["path"];
    ASSERT_FALSE(path.empty());
    const auto& mid = path[path.size() / 2];
    const Eigen::Vector3d c(mid[0].get<double>(), mid[1].get<double>(), (*whole)->bounds().center().z());
    const Eigen::Vector3d da = ta.topLeftCorner<3, 3>() * c + ta.topRightCorner<3, 1>();
    const Eigen::Vector3d db = tb.topLeftCorner<3, 3>() * c + tb.topRightCorner<3, 1>();
    EXPECT_LT((da - db).norm(), 2e-3) << "fragment " << k;
  }
}

}  // namespace
}  // namespace sscreg::reference
