// The sscreg binary as users and scripts run it: output, exit codes, messages.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "core/io/point_io.hpp"
#include "tests/support/test_support.hpp"

namespace {

struct CliRun {
  int code = -1;
  std::string out, err;
};

CliRun run(const std::string& args) {
  sscreg::test::TempDir tmp;
  const std::string cmd = std::string(SSCREG_CLI) + " " + args + " > " + tmp.path("out") + " 2> " + tmp.path("err");
  CliRun r;
  const int status = std::system(cmd.c_str());
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = sscreg::test::read_file(tmp.path("out"));
  r.err = sscreg::test::read_file(tmp.path("err"));
  return r;
}

TEST(Cli, InfoPrintsJsonAndExitsZero) {
  SSCREG_REQUIRE_REAL_DATA();
  const CliRun r = run(sscreg::test::real_data("pdal_las/simple.las"));
  // "info" is the verb; without it CLI11 refuses.
  EXPECT_NE(r.code, 0);
  const CliRun ok = run("info " + sscreg::test::real_data("pdal_las/simple.las"));
  ASSERT_EQ(ok.code, 0) << ok.err;
  const auto j = nlohmann::json::parse(ok.out);
  EXPECT_EQ(j["points"], 1065);
  EXPECT_EQ(j["point_format"], 3);
  EXPECT_TRUE(ok.err.empty()) << "no progress noise when stderr is not a terminal: " << ok.err;
}

TEST(Cli, InfoGivesTheCrsUnitsAndRegisterAndAlignRefuseFeet) {
  SSCREG_REQUIRE_REAL_DATA();
  const std::string feet = sscreg::test::real_data("mls_certainty3d/certainty3d-color-utm-feet-navd88.las");
  const CliRun info = run("info " + feet);
  ASSERT_EQ(info.code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["crs_units"]["horizontal"]["unit"], "US survey foot") << j["crs_units"].dump();
  EXPECT_EQ(j["crs_units"]["vertical"]["unit"], "US survey foot");
  sscreg::test::TempDir tmp;
  const CliRun reg = run("register --source " + feet + " --reference " + feet + " --out " + tmp.path("out"));
  EXPECT_EQ(reg.code, 3);
  EXPECT_THAT(reg.err, ::testing::HasSubstr("US survey foot"));
  const std::string metric_height_feet = sscreg::test::real_data("pdal_las/autzen-bmx-2010.las");
  const CliRun align = run("align --source " + metric_height_feet + " --target " + sscreg::test::real_data("pdal_las/autzen-bmx-2023.las"));
  EXPECT_EQ(align.code, 3);
  EXPECT_THAT(align.err, ::testing::HasSubstr("heights in US survey foot"));
  EXPECT_TRUE(align.out.empty()) << align.out;
  const CliRun forced = run("align --ignore-crs-units --source " + metric_height_feet + " --target " +
                            sscreg::test::real_data("pdal_las/autzen-bmx-2023.las"));
  EXPECT_EQ(forced.code, 0) << forced.err;
  EXPECT_TRUE(nlohmann::json::parse(forced.out).contains("transform"));
}

TEST(Cli, InfoOnBadInputExitsNonZeroNamingTheFile) {
  sscreg::test::TempDir tmp;
  sscreg::test::write_file(tmp.path("bad.las"), "LASF but far too short");
  const CliRun r = run("info " + tmp.path("bad.las"));
  EXPECT_EQ(r.code, 3);
  EXPECT_THAT(r.err, ::testing::HasSubstr(tmp.path("bad.las")));
  EXPECT_THAT(r.err, ::testing::HasSubstr("truncated LAS header"));
  const CliRun dir = run("info " + tmp.dir().string());
  EXPECT_EQ(dir.code, 3);
  EXPECT_THAT(dir.err, ::testing::HasSubstr("is a directory"));
}

TEST(Cli, ConvertRoundTripsThroughEveryFormat) {
  SSCREG_REQUIRE_REAL_DATA();
  sscreg::test::TempDir tmp;
  const std::string src = sscreg::test::real_data("pdal_las/simple.las");
  std::string prev = src;
  for (const char* ext : {"ply", "pcd", "csv", "las"}) {
    const std::string next = tmp.path(std::string("x.") + ext);
    const CliRun r = run("convert " + prev + " " + next);
    ASSERT_EQ(r.code, 0) << r.err;
    prev = next;
  }
  auto a = sscreg::io::read_cloud(src);
  auto b = sscreg::io::read_cloud(prev);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  for (std::size_t i = 0; i < a->size(); ++i) {
    ASSERT_LT((a->absolute(i) - b->absolute(i)).cwiseAbs().maxCoeff(), 0.0051) << i;  // 1 cm file scale
    ASSERT_EQ(a->gps_time[i], b->gps_time[i]);
    ASSERT_EQ(a->intensity[i], b->intensity[i]);
    ASSERT_EQ(a->classification[i], b->classification[i]);
    ASSERT_EQ(a->rgb[i], b->rgb[i]);
  }
}

TEST(Cli, ConvertCompressesToLazAndBackLosslessly) {
  SSCREG_REQUIRE_REAL_DATA();
  sscreg::test::TempDir tmp;
  const std::string src = sscreg::test::real_data("pdal_las/test1_4.las");  // 1.16e-6 scale: no float path
  const CliRun z = run("convert " + src + " " + tmp.path("t.laz"));
  ASSERT_EQ(z.code, 0) << z.err;
  EXPECT_THAT(z.err, ::testing::HasSubstr("ratio"));
  const CliRun info = run("info " + tmp.path("t.laz"));
  ASSERT_EQ(info.code, 0) << info.err;
  EXPECT_THAT(info.out, ::testing::HasSubstr("LAZ 1.4 point format 6, 1 chunk"));
  ASSERT_EQ(run("convert " + tmp.path("t.laz") + " " + tmp.path("t.las")).code, 0);
  const std::string a = sscreg::test::read_file(src), b = sscreg::test::read_file(tmp.path("t.las"));
  std::uint32_t oa, ob;
  std::memcpy(&oa, a.data() + 96, 4);
  std::memcpy(&ob, b.data() + 96, 4);
  EXPECT_TRUE(a.substr(oa) == b.substr(ob)) << "point records differ after LAS -> LAZ -> LAS";
  // A damaged LAZ is refused with the file named, exit code 3 (bad input).
  std::string cut = sscreg::test::read_file(tmp.path("t.laz"));
  sscreg::test::write_file(tmp.path("cut.laz"), cut.substr(0, cut.size() - 40));
  const CliRun bad = run("convert " + tmp.path("cut.laz") + " " + tmp.path("x.las"));
  EXPECT_EQ(bad.code, 3) << bad.err;
  EXPECT_THAT(bad.err, ::testing::HasSubstr("cut.laz"));
}

// Text whose points lie farther apart than a LAS file holds at the text's millimetre scale (one
// at the UTM origin, one 5,334 km north): refused as bad input (exit 3), naming the output, the
// point and the coordinate, and saying what holds it; PLY does.
TEST(Cli, ConvertRefusesPointsALasFileCannotHoldAsBadInput) {
  sscreg::test::TempDir tmp;
  sscreg::test::write_file(tmp.path("wide.xyz"), "691000.123 5334000.123 500.123\n0.001 0.001 0.001\n");
  const CliRun r = run("convert " + tmp.path("wide.xyz") + " " + tmp.path("wide.las"));
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_THAT(r.err, ::testing::HasSubstr("wide.las: point 1: y = 0 cannot be stored"));
  EXPECT_THAT(r.err, ::testing::HasSubstr("write .ply or .pcd"));
  const CliRun ply = run("convert " + tmp.path("wide.xyz") + " " + tmp.path("wide.ply"));
  EXPECT_EQ(ply.code, 0) << ply.err;
}

TEST(Cli, SimulateWritesADriveAndRefusesUnknownPresets) {
  sscreg::test::TempDir tmp;
  const CliRun r = run("simulate --preset tiny --seed 2 --threads 1 --out " + tmp.path("d"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GT(j["source_points"].get<int>(), 100000);
  EXPECT_EQ(j["threads"], 1);
  for (const char* f : {"source.las", "truth.las", "reference.las", "trajectory.csv", "truth.json"})
    EXPECT_TRUE(std::filesystem::exists(tmp.path(std::string("d/") + f))) << f;
  const CliRun bad = run("simulate --preset nowhere --out " + tmp.path("e"));
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, ::testing::HasSubstr("unknown simulator preset 'nowhere'"));
  // The experiment switches reach the truth, and a wrong part is named.
  const CliRun biased = run("simulate --preset tiny --seed 2 --initial-error 0.02,-0.01,0 --als-noise-m 0 --reference-parts mobile --out " +
                            tmp.path("f"));
  ASSERT_EQ(biased.code, 0) << biased.err;
  EXPECT_EQ(nlohmann::json::parse(biased.out)["als_points"], 0);
  std::ifstream truth(tmp.path("f/truth.json"));
  const auto t = nlohmann::json::parse(truth);
  EXPECT_EQ(t["drift"]["offset"], nlohmann::json::array({0.02, -0.01, 0.0}));
  EXPECT_EQ(t["config"]["als_noise_m"], 0.0);
  EXPECT_EQ(t["config"]["reference_airborne"], false);
  // A stop where and as long as asked: standing at the start for 40 s.
  const CliRun standing = run("simulate --preset tiny --seed 2 --stop-at 0 --stop-s 40 --out " + tmp.path("s"));
  ASSERT_EQ(standing.code, 0) << standing.err;
  std::ifstream st(tmp.path("s/truth.json"));
  const auto ts = nlohmann::json::parse(st);
  EXPECT_NEAR(ts["time"]["stop"][0].get<double>(), ts["time"]["begin"].get<double>(), 0.05);
  EXPECT_NEAR(ts["time"]["stop"][1].get<double>() - ts["time"]["stop"][0].get<double>(), 40.0, 0.05);
  EXPECT_EQ(ts["config"]["stop_at"], 0.0);
  EXPECT_EQ(run("simulate --preset tiny --stop-at 1.5 --out " + tmp.path("t")).code, 2) << "outside the leg";
  const CliRun part = run("simulate --preset tiny --reference-parts airborne,cars --out " + tmp.path("g"));
  EXPECT_EQ(part.code, 2);
  EXPECT_THAT(part.err, ::testing::HasSubstr("unknown part 'cars'"));
}

// Simulates a tiny drive into tmp/d; returns register's --source, --reference and --trajectory for it.
std::string tiny_drive(sscreg::test::TempDir& tmp, int seed) {
  const std::string d = tmp.path("d");
  EXPECT_EQ(run("simulate --preset tiny --seed " + std::to_string(seed) + " --out " + d).code, 0);
  return "--source " + d + "/source.las --reference " + d + "/reference.las --trajectory " + d + "/trajectory.csv";
}

TEST(Cli, RegisterTakesItsSettingsFromAConfigFileAndFlagsGivenOverrideIt) {
  sscreg::test::TempDir tmp;
  const std::string drive = tiny_drive(tmp, 3);
  {
    std::ofstream cfg(tmp.path("cfg.yaml"));
    cfg << "# a user's settings\nfragmentation: fixed:20\nmotion: linear\nquality: {enabled: false}\nfragmenter: {max_stop_join_s: 12}\n";
  }
  const CliRun r = run("register " + drive + " --config " + tmp.path("cfg.yaml") + " --motion rigid --out " + tmp.path("out"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rep = nlohmann::json::parse(sscreg::test::read_file(tmp.path("out/report.json")));
  const auto& o = rep["options"];
  EXPECT_EQ(o["fragmentation"], "fixed:20");
  EXPECT_EQ(o["motion"], "rigid") << "the flag given overrides the file";
  EXPECT_EQ(o["quality"]["enabled"], false);
  EXPECT_EQ(o["fragmenter"]["max_stop_join_s"], 12.0);
  EXPECT_EQ(o["gicp"]["max_iterations"], 50) << "what the file leaves keeps its default";
  const auto& frags = rep["fragments"];
  ASSERT_GE(frags.size(), 2u);
  for (std::size_t k = 0; k + 1 < frags.size(); ++k) {
    EXPECT_NEAR(frags[k]["gps_time"][1].get<double>() - frags[k]["gps_time"][0].get<double>(), 20.0, 1e-6) << k;
    EXPECT_EQ(frags[k]["fine"]["motion"]["model"], "rigid") << k;
  }
  EXPECT_EQ(rep["summary"]["quality"]["computed"], false);
  // The recorded options are a settings file: `sscreg config` reads them back unchanged.
  {
    std::ofstream again(tmp.path("again.json"));
    again << o.dump();
  }
  const CliRun shown = run("config --config " + tmp.path("again.json"));
  ASSERT_EQ(shown.code, 0) << shown.err;
  EXPECT_EQ(nlohmann::json::parse(shown.out), o);
  // A bad file: refused before any work, naming the file, key and line.
  {
    std::ofstream bad(tmp.path("bad.yaml"));
    bad << "gicp:\n  max_iterations: 0\n";
  }
  const CliRun refused = run("register " + drive + " --config " + tmp.path("bad.yaml") + " --out " + tmp.path("out2"));
  EXPECT_EQ(refused.code, 3);
  EXPECT_THAT(refused.err, ::testing::HasSubstr(tmp.path("bad.yaml") + ": 'gicp.max_iterations' (line 2): expected an integer >= 1"));
  EXPECT_FALSE(std::filesystem::exists(tmp.path("out2")));
  // Settings under which no fragment can register: the run finishes and writes its report,
  // but exits 4 saying so, so a script does not publish the drive as registered.
  {
    std::ofstream none(tmp.path("none.yaml"));
    none << "planar_voxels: {min_points: 1000000000}\nquality: {enabled: false}\n";
  }
  const CliRun nothing = run("register " + drive + " --config " + tmp.path("none.yaml") + " --out " + tmp.path("out3"));
  EXPECT_EQ(nothing.code, 4) << nothing.err;
  EXPECT_THAT(nothing.err, ::testing::HasSubstr("no fragment of the drive was registered ("));
  EXPECT_TRUE(std::filesystem::exists(tmp.path("out3/report.json")));
  EXPECT_EQ(nlohmann::json::parse(sscreg::test::read_file(tmp.path("out3/report.json")))["summary"]["ok"], 0);
}

// On a terminal `sscreg register` shows the stage, fragment i/n and points/s on one line
// (script(1) gives it a pseudo-terminal); through a pipe it stays quiet.
TEST(Cli, TextFromFilesThatIsNotUtf8ComesOutAsValidJson) {
  // A delivery named in Latin-1 ("été") whose header's generating software holds bytes that are
  // not UTF-8: info and register print and write valid JSON, the bytes as U+FFFD. (They ended
  // the run with an uncaught JSON exception, after the whole registration.)
  sscreg::test::TempDir tmp;
  const std::string d = tmp.path("d");
  ASSERT_EQ(run("simulate --preset tiny --seed 5 --out " + d).code, 0);
  std::string las = sscreg::test::read_file(d + "/source.las");
  las[58] = '\xFF';
  las[59] = '\xFE';
  const std::string latin1 = tmp.path("drive-\xE9t\xE9.las");
  std::ofstream(latin1, std::ios::binary) << las;
  const std::string fffd = "\xEF\xBF\xBD";
  const CliRun info = run("info '" + latin1 + "'");
  ASSERT_EQ(info.code, 0) << info.err;
  const auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["generating_software"].get<std::string>().rfind(fffd + fffd, 0), 0u) << j["generating_software"];
  const CliRun reg = run("register --source '" + latin1 + "' --reference " + d + "/reference.las --trajectory " + d +
                         "/trajectory.csv --out " + tmp.path("out"));
  ASSERT_EQ(reg.code, 0) << reg.err;
  const auto rep = nlohmann::json::parse(sscreg::test::read_file(tmp.path("out/report.json")));
  EXPECT_NE(rep["source"].get<std::string>().find("drive-" + fffd + "t" + fffd + ".las"), std::string::npos) << rep["source"];
  EXPECT_TRUE(nlohmann::json::accept(reg.out)) << "the summary on stdout: " << reg.out;
}

TEST(Cli, RegisterShowsProgressWithPointsPerSecondOnATerminalOnly) {
  sscreg::test::TempDir tmp;
  const std::string args = "register " + tiny_drive(tmp, 5) + " --coarse off";
  const std::string cmd = "script -qec \"" + std::string(SSCREG_CLI) + " " + args + " --out " + tmp.path("tty") + "\" /dev/null > " +
                          tmp.path("typescript") + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string shown = sscreg::test::read_file(tmp.path("typescript"));
  EXPECT_THAT(shown, ::testing::ContainsRegex("fine +[0-9]+/[0-9]+ fragments, [0-9.]+ M points, [0-9.]+ M points/s"));
  EXPECT_THAT(shown, ::testing::HasSubstr("write"));
  const CliRun piped = run(args + " --out " + tmp.path("pipe"));
  ASSERT_EQ(piped.code, 0) << piped.err;
  EXPECT_THAT(piped.err, ::testing::Not(::testing::HasSubstr("points/s"))) << "quiet when stderr is not a terminal";
}

// --reference-cache: the first run indexes the reference and keeps it, the next loads it and
// registers the same; a changed reference setting makes it stale (rebuilt, said so), and a
// damaged cache is reported and rebuilt, never fatal.
TEST(Cli, RegisterKeepsTheIndexedReferenceInACacheAndRebuildsItWhenStaleOrDamaged) {
  sscreg::test::TempDir tmp;
  const std::string drive = tiny_drive(tmp, 4) + " --coarse off --reference-cache " + tmp.path("ref.cache");
  const CliRun first = run("register " + drive + " --out " + tmp.path("a"));
  ASSERT_EQ(first.code, 0) << first.err;
  EXPECT_THAT(first.err, ::testing::HasSubstr("reference indexed and cached"));
  ASSERT_TRUE(std::filesystem::exists(tmp.path("ref.cache")));
  const CliRun second = run("register " + drive + " --out " + tmp.path("b"));
  ASSERT_EQ(second.code, 0) << second.err;
  EXPECT_THAT(second.err, ::testing::HasSubstr("reference loaded from the cache"));
  const auto ra = nlohmann::json::parse(sscreg::test::read_file(tmp.path("a/report.json")));
  const auto rb = nlohmann::json::parse(sscreg::test::read_file(tmp.path("b/report.json")));
  ASSERT_EQ(ra["fragments"].size(), rb["fragments"].size());
  for (std::size_t k = 0; k < ra["fragments"].size(); ++k) {
    EXPECT_EQ(rb["fragments"][k]["status"], "ok") << k;
    for (int e = 0; e < 16; ++e)
      EXPECT_NEAR(ra["fragments"][k]["transform"][e].get<double>(), rb["fragments"][k]["transform"][e].get<double>(), 1e-9) << k;
  }
  // The reference's time is this run's (indexing and caching it, then loading it), as the
  // run says on stderr ("... in 1.2 s").
  for (const auto* r : {&first, &second}) {
    const auto& rep = r == &first ? ra : rb;
    const std::size_t at = r->err.find(" s (" + tmp.path("ref.cache"));
    ASSERT_NE(at, std::string::npos) << r->err;
    const double said = std::stod(r->err.substr(r->err.rfind(" in ", at) + 4));
    EXPECT_NEAR(rep["timing"]["reference_s"].get<double>(), said, 0.051) << r->err;
    EXPECT_GT(rep["timing"]["reference_s"].get<double>(), 0.01);
    double stages = 0.0;  // the total is the stages' sum, the reference's included
    for (const char* s : {"read_s", "reference_s", "fragment_s", "drive_coarse_s", "fine_s", "quality_s", "write_s"})
      stages += rep["timing"][s].get<double>();
    EXPECT_NEAR(rep["timing"]["total_s"].get<double>(), stages, 0.05 * stages + 0.05) << rep["timing"].dump();
  }
  {
    std::ofstream cfg(tmp.path("ref.yaml"));
    cfg << "reference: {normal_neighbors: 16}\n";
  }
  const CliRun stale = run("register " + drive + " --config " + tmp.path("ref.yaml") + " --out " + tmp.path("c"));
  ASSERT_EQ(stale.code, 0) << stale.err;
  EXPECT_THAT(stale.err, ::testing::HasSubstr("reference cache not used"));
  EXPECT_THAT(stale.err, ::testing::HasSubstr("stale"));
  EXPECT_THAT(stale.err, ::testing::HasSubstr("reference indexed and cached"));
  std::filesystem::resize_file(tmp.path("ref.cache"), 1000);  // damaged: cut short
  const CliRun damaged = run("register " + drive + " --config " + tmp.path("ref.yaml") + " --out " + tmp.path("d2"));
  ASSERT_EQ(damaged.code, 0) << damaged.err;
  EXPECT_THAT(damaged.err, ::testing::HasSubstr("reference cache not used"));
  EXPECT_THAT(damaged.err, ::testing::HasSubstr("reference indexed and cached"));
}

}  // namespace
