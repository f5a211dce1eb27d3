// sscreg register end to end on a simulated drive: report contract, every point written,
// and registration moving every fragment towards the truth.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>

#include <Eigen/Core>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/io/crs.hpp"
#include "core/io/point_io.hpp"
#include "core/io/trajectory.hpp"
#include "core/fine/kdtree.hpp"
#include "core/pipeline/register.hpp"
#include "core/quality/stable_patches.hpp"
#include "core/sim/evaluate.hpp"
#include "core/sim/scene.hpp"
#include "core/sim/urban_drive.hpp"
#include "tests/support/test_support.hpp"

namespace sscreg {
namespace {

// A simulated drive's reference indexed once, for several registrations with `opts`' settings.
Result<std::shared_ptr<const reference::ReferenceIndex>> reference_of(const std::string& sim_dir, const pipeline::RegisterOptions& opts) {
  const std::vector<std::string> files{sim_dir + "/reference.las"};
  auto origin = reference::ReferenceIndex::origin_for_files(files);
  if (!origin.ok()) return origin.status();
  return reference::ReferenceIndex::build(files, *origin, pipeline::reference_options(opts));
}

TEST(Register, TinyDriveReportAndCorrectedCloud) {
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim"), out = tmp.path("out");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 4), sim_dir).ok());
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", out, {}};
  pipeline::RegisterOptions opts;
  opts.fragmenter.max_duration_s = 20.0;  // the tiny street is short: several fragments still
  auto rep = pipeline::register_drive(in, opts);
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  std::ifstream f(out + "/report.json");
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["schema"], "sscreg.report/1");
  const auto& frags = j["fragments"];
  ASSERT_GE(frags.size(), 2u);
  std::size_t points = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& fr = frags[k];
    EXPECT_EQ(fr["index"], k);
    EXPECT_EQ(fr["transform"].size(), 16u);
    EXPECT_TRUE(fr["status"] == "ok" || fr["status"] == "failed");
    if (k > 0) {
      EXPECT_EQ(fr["gps_time"][0].get<double>(), frags[k - 1]["gps_time"][1].get<double>()) << "no gaps";
    }
    for (const char* key : {"ssc", "coarse", "fine"}) EXPECT_TRUE(fr.contains(key)) << key;
    const double ratio = fr["fine"]["translation_information_ratio"].get<double>();
    EXPECT_GE(ratio, 0.0);
    EXPECT_LE(ratio, 1.0 + 1e-9);
    EXPECT_EQ(fr["fine"]["weak_translation"].get<bool>(), ratio < 0.003);
    EXPECT_NEAR(Eigen::Map<const Eigen::Vector3d>(fr["fine"]["weakest_translation_direction"].get<std::vector<double>>().data()).norm(), 1.0, 1e-6);
    points += fr["points"].get<std::size_t>();
  }
  // report.html: self-contained (no scripts, no external resources), with the charts, and
  // `sscreg report DIR` re-renders the same page from report.json.
  const std::string html = test::read_file(out + "/report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  for (const char* needle : {"Fragment layout", "M3C2 on stable patches", "Rz (deg)", "tx (mm)", "path coloured by tz", "Translation magnitude"})
    EXPECT_NE(html.find(needle), std::string::npos) << needle;
  for (const char* banned : {"<script", "src=", "href=", "@import", "url("}) EXPECT_EQ(html.find(banned), std::string::npos) << banned;
  std::filesystem::remove(out + "/report.html");
  const std::string cmd = std::string(SSCREG_CLI) + " report " + out + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(test::read_file(out + "/report.html"), html);
  // A fragment whose quality is bad says why in its row.
  {
    test::TempDir edited;
    nlohmann::json r = j;
    r["fragments"][0]["quality"]["verdict"] = "bad";
    r["fragments"][0]["quality"]["why"] = "axis X (facades along the street): mean |M3C2| 0.015 m above 0.010 m";
    std::ofstream(edited.path("report.json")) << r.dump();
    ASSERT_EQ(std::system((std::string(SSCREG_CLI) + " report " + edited.path("") + " 2>/dev/null").c_str()), 0);
    EXPECT_NE(test::read_file(edited.path("report.html")).find("quality: axis X (facades along the street): mean |M3C2| 0.015 m"),
              std::string::npos);
  }
  // A report.json edited by hand or of another version: refused naming the file (exit 3), not
  // an abort (fields of the wrong type threw out of the renderer), and report.html left alone.
  for (const auto& [edit, needle] : std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>>{
           {[](nlohmann::json& r) { r["fragments"][0]["gps_time"] = "yesterday"; }, "lacks a field sscreg.report/1 has"},
           {[](nlohmann::json& r) { r["fragments"][0]["status"] = 5; }, "lacks a field sscreg.report/1 has"},
           {[](nlohmann::json& r) { r["summary"] = nlohmann::json::array(); }, "lacks a field sscreg.report/1 has"},
           {[](nlohmann::json& r) { r["schema"] = nlohmann::json::array(); }, "schema [], expected \"sscreg.report/1\""}}) {
    test::TempDir edited;
    nlohmann::json r = j;
    edit(r);
    std::ofstream(edited.path("report.json")) << r.dump();
    const std::string again = std::string(SSCREG_CLI) + " report " + edited.path("") + " 2> " + edited.path("err");
    const int status = std::system(again.c_str());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 3) << needle << " " << r.dump().substr(0, 200);
    const std::string err = test::read_file(edited.path("err"));
    EXPECT_NE(err.find("report.json: "), std::string::npos) << err;
    EXPECT_NE(err.find(needle), std::string::npos) << err;
    EXPECT_FALSE(std::filesystem::exists(edited.path("report.html")));
  }

  // Every input point comes out, attributes kept.
  auto src = io::read_cloud(sim_dir + "/source.las");
  auto reg = io::read_cloud(out + "/registered.las");
  ASSERT_TRUE(src.ok() && reg.ok());
  ASSERT_EQ(reg->size(), src->size());
  EXPECT_EQ(points, src->size());
  EXPECT_EQ(reg->attrs, src->attrs);
  for (std::size_t i = 0; i < src->size(); i += 101) {
    ASSERT_EQ(reg->gps_time[i], src->gps_time[i]);
    ASSERT_EQ(reg->intensity[i], src->intensity[i]);
  }
  // Accuracy against the truth: registered fragments are closer to it than the drive was.
  auto ev = sim::evaluate_report(sim_dir, j);
  ASSERT_TRUE(ev.ok()) << ev.status().to_string();
  double err = 0, ident = 0;
  for (const auto& r : (*ev)["fragments"]) {
    if (r["status"] != "ok") continue;
    err += r["error_m"].get<double>();
    ident += r["identity_m"].get<double>();
  }
  EXPECT_LT(err, 0.6 * ident) << ev->dump(2);
}

// The tiny drive (its street `length_m` long) with a 25 s stop at `stop_at` of its outbound leg,
// registered with `opts` and without a stop's refits.
struct StopRuns {
  std::string sim_dir;
  nlohmann::json rep, plain;
};
StopRuns register_tiny_stop(const test::TempDir& tmp, double length_m, double stop_at, const pipeline::RegisterOptions& opts) {
  StopRuns r;
  r.sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("tiny", 6);
  cfg.stop_s = 25.0;
  cfg.stop_at = stop_at;
  cfg.street_length_m = length_m;
  EXPECT_TRUE(sim::write_drive(cfg, r.sim_dir).ok());
  pipeline::RegisterInput in{r.sim_dir + "/source.las", {r.sim_dir + "/reference.las"}, r.sim_dir + "/trajectory.csv", tmp.path("out"), {}};
  auto rep = pipeline::register_drive(in, opts);
  EXPECT_TRUE(rep.ok()) << rep.status().to_string();
  pipeline::RegisterOptions off = opts;
  off.fine.stop_drift_order = 1;
  in.out_dir = tmp.path("off");
  auto plain = pipeline::register_drive(in, off);
  EXPECT_TRUE(plain.ok()) << plain.status().to_string();
  if (rep.ok()) r.rep = *rep;
  if (plain.ok()) r.plain = *plain;
  return r;
}

// Prints each stop fragment's excess above its floor, with and without the refits (the figures
// BENCHMARKS quotes for the tiny drive).
void print_stop_excess(const StopRuns& r) {
  auto ev = sim::evaluate_report(r.sim_dir, r.rep), ev_plain = sim::evaluate_report(r.sim_dir, r.plain);
  ASSERT_TRUE(ev.ok() && ev_plain.ok());
  const auto& frags = r.rep["fragments"];
  for (std::size_t k = 0; k < frags.size(); ++k)
    if (frags[k]["ssc"]["holds_stop"].get<bool>())
      std::printf("stop fragment %zu: %.2f mm above its floor, %.2f mm without the refit\n", k,
                  1e3 * (*ev)["fragments"][k]["excess_m"].get<double>(), 1e3 * (*ev_plain)["fragments"][k]["excess_m"].get<double>());
}

TEST(Register, AFragmentHoldingAStopIsFittedAgainOnCurvesAndHeldToItsNeighboursAndTheBetterFitIsKept) {
  // The tiny drive with a 25 s stop: the fragment that holds it is fitted again (without trees
  // and cars, on a cubic and on a quadratic drift), a refit admitted when its poles lie at least
  // fine.stop_pole_gain closer to the reference's or it meets its neighbours' fits more closely
  // where they join, and of the admitted the one meeting them more closely kept. Then once more
  // on a cubic with its ends held to its neighbours' fits (fine.stop_anchor_weight), which
  // replaces the fit chosen so far when its poles lie closer by fine.stop_pole_gain. No other
  // fragment is touched. The polynomial refits, as before the knots (fine.stop_knot_s 0, its
  // window, anchors and no blind stands).
  pipeline::RegisterOptions opts;
  ASSERT_EQ(opts.fine.stop_drift_order, 3) << "on by default";
  ASSERT_TRUE(opts.fine.stop_poles_choose && opts.fine.stop_ends_choose) << "both checks by default";
  ASSERT_GT(opts.fine.stop_anchor_weight, 0.0) << "the anchored refit by default";
  opts.fine.stop_knot_s = 0.0;
  opts.fine.stop_neighbour_window_s = 2.0;
  opts.fine.stop_anchor_weight = 1000.0;
  opts.fine.stop_blind_heading = false;
  test::TempDir tmp;
  const StopRuns r = register_tiny_stop(tmp, 140.0, 0.35, opts);  // seed 6: the refit drifts and both fits see poles
  const auto& frags = r.rep["fragments"];
  const auto& plain_frags = r.plain["fragments"];
  ASSERT_EQ(frags.size(), plain_frags.size());
  int stops = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& fr = frags[k];
    EXPECT_FALSE(plain_frags[k]["fine"].contains("stop_refit")) << "stop_drift_order 1: no refit";
    if (!fr["ssc"]["holds_stop"].get<bool>()) {
      EXPECT_FALSE(fr["fine"].contains("stop_refit")) << "fragment " << k;
      EXPECT_EQ(fr["transform"], plain_frags[k]["transform"]) << "fragment " << k << " is not a stop's";
      continue;
    }
    ++stops;
    // Two refits, a cubic and a quadratic: each admitted when its poles or its ends say so; of
    // the admitted, the one meeting its neighbours more closely is kept and reported.
    double gap[2] = {0, 0};
    bool admitted[2] = {false, false}, kept[2] = {false, false};
    const char* field[2] = {"stop_refit", "stop_refit_lower_order"};
    for (int slot = 0; slot < 2; ++slot) {
      ASSERT_TRUE(fr["fine"].contains(field[slot])) << fr["fine"].dump(2);
      const auto& st = fr["fine"][field[slot]];
      EXPECT_EQ(st["refit_order"], 3 - slot);
      EXPECT_TRUE(st["filtered"].get<bool>());
      EXPECT_LT(st["points"].get<std::size_t>(), fr["static_points"].get<std::size_t>()) << "the tiny street's trees and cars go";
      const double a = st["pole_rms_m"][0].get<double>(), b = st["pole_rms_m"][1].get<double>();
      std::printf("stop fragment %zu, order %d: %s\n", k, 3 - slot, st["why"].get<std::string>().c_str());
      EXPECT_EQ(st["why"].get<std::string>().find("did not drift"), std::string::npos) << "seed 6's refits drift on their curves";
      ASSERT_TRUE(st["poles_seen"].get<bool>()) << st.dump(2);
      EXPECT_EQ(st["poles_say"].get<bool>(), b < (1.0 - opts.fine.stop_pole_gain) * a) << st.dump(2);
      // A gap at each join with a neighbour (all fitted here), for either fit.
      double gf = 0, gr = 0;
      int n = 0;
      for (std::size_t side = 0; side < 2; ++side) {
        const bool joins = side == 0 ? k > 0 : k + 1 < frags.size();
        ASSERT_EQ(st["end_gap_m"]["first"][side].is_number(), joins) << st.dump(2);
        ASSERT_EQ(st["end_gap_m"]["refit"][side].is_number(), joins) << st.dump(2);
        if (!joins) continue;
        gf += std::pow(st["end_gap_m"]["first"][side].get<double>(), 2);
        gr += std::pow(st["end_gap_m"]["refit"][side].get<double>(), 2);
        ++n;
      }
      EXPECT_GT(gf, 0.0);
      EXPECT_EQ(st["ends_say"].get<bool>(), gr < gf) << st.dump(2);
      admitted[slot] = st["admitted"].get<bool>();
      EXPECT_EQ(admitted[slot], st["poles_say"].get<bool>() || st["ends_say"].get<bool>()) << st.dump(2);
      kept[slot] = st["kept"].get<bool>();
      EXPECT_TRUE(!kept[slot] || admitted[slot]) << st.dump(2);
      gap[slot] = std::sqrt(gr / n);
    }
    // The anchored refit: its ends held where the neighbours' fits put the points recorded
    // within 1 s of each join, so it meets them more closely than the first fit; compared by its
    // poles with the fit chosen above.
    ASSERT_TRUE(fr["fine"].contains("stop_refit_anchored")) << fr["fine"].dump(2);
    const auto& an = fr["fine"]["stop_refit_anchored"];
    std::printf("stop fragment %zu, anchored: %s\n", k, an["why"].get<std::string>().c_str());
    EXPECT_EQ(an["refit_order"], 3);
    EXPECT_GT(an["anchors"].get<std::size_t>(), 100u);
    double ga = 0, gf = 0;
    for (std::size_t side = 0; side < 2; ++side) {
      const bool joins = side == 0 ? k > 0 : k + 1 < frags.size();
      ASSERT_EQ(an["end_gap_m"][side].is_number(), joins) << an.dump(2);
      if (!joins) continue;
      ga += std::pow(an["end_gap_m"][side].get<double>(), 2);
      gf += std::pow(fr["fine"]["stop_refit"]["end_gap_m"]["first"][side].get<double>(), 2);
    }
    EXPECT_LT(ga, 0.5 * gf) << "held to its neighbours: " << an.dump(2);
    const bool chose_refit = admitted[0] || admitted[1];
    EXPECT_EQ(an["compared_with"], chose_refit ? fmt::format("order-{} refit", admitted[0] && (!admitted[1] || gap[0] < gap[1]) ? 3 : 2) : "first fit") << an.dump(2);
    ASSERT_TRUE(an["poles_seen"].get<bool>()) << an.dump(2);
    const double pa = an["pole_rms_m"][0].get<double>(), pb = an["pole_rms_m"][1].get<double>();
    EXPECT_EQ(an["poles_say"].get<bool>(), pb < (1.0 - opts.fine.stop_pole_gain) * pa) << an.dump(2);
    const bool anchored_kept = an["kept"].get<bool>();
    EXPECT_EQ(anchored_kept, an["poles_say"].get<bool>());
    EXPECT_FALSE(kept[0] && kept[1]) << "one fit is kept";
    EXPECT_EQ(kept[0] || kept[1], chose_refit && !anchored_kept) << "an admitted refit is kept unless the anchored one replaces it";
    if (admitted[0] && admitted[1] && !anchored_kept) {
      EXPECT_EQ(kept[0], gap[0] < gap[1]) << "the one meeting its neighbours more closely";
    }
    const std::string model = fr["fine"]["motion"]["model"].get<std::string>();
    EXPECT_EQ(model, kept[0] || anchored_kept ? "cubic" : kept[1] ? "quadratic" : plain_frags[k]["fine"]["motion"]["model"].get<std::string>())
        << "the kept fit is the one reported";
    EXPECT_EQ(fr["transform"] == plain_frags[k]["transform"], !kept[0] && !kept[1] && !anchored_kept);
  }
  EXPECT_GE(stops, 1) << "the tiny drive's stop lies inside a fragment";
  print_stop_excess(r);
}

TEST(Register, AStopHeldAtBothEndsIsKeptAndFittedThroughItsNeighboursSeconds) {
  // By default (fine.stop_anchored_always, fine.stop_neighbour_window_s 4, fine.stop_knot_s 2,
  // fine.stop_blind_heading): a stop's fragment between two fitted neighbours is refitted once,
  // on knots every 2 s through its own points and those its neighbours recorded within the
  // window of each join, its stand blind along the heading, its ends held where the neighbours'
  // fits put them. That refit is kept, the unanchored ones are not made, and the fragment's
  // transform is the summary over its own time span. No other fragment is touched.
  pipeline::RegisterOptions opts;
  ASSERT_TRUE(opts.fine.stop_anchored_always) << "the default";
  ASSERT_FALSE(opts.fine.stop_anchor_neighbour_side) << "the default: the stop's own points held";
  ASSERT_EQ(opts.fine.stop_neighbour_window_s, 4.0) << "the default";
  ASSERT_EQ(opts.fine.stop_knot_s, 2.0) << "the default";
  ASSERT_TRUE(opts.fine.stop_blind_heading) << "the default";
  test::TempDir tmp;
  const StopRuns r = register_tiny_stop(tmp, 240.0, 0.5, opts);  // a longer street, the stop in its middle: [20, 60) s
  const auto& frags = r.rep["fragments"];
  ASSERT_EQ(frags.size(), r.plain["fragments"].size());
  int stops = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& fr = frags[k];
    const auto& pf = r.plain["fragments"][k];
    if (!fr["ssc"]["holds_stop"].get<bool>()) {
      EXPECT_EQ(fr["transform"], pf["transform"]) << "fragment " << k << " is not a stop's";
      continue;
    }
    ++stops;
    ASSERT_TRUE(k > 0 && k + 1 < frags.size()) << "the stop lies between moving fragments";
    EXPECT_FALSE(fr["fine"].contains("stop_refit")) << "held, the unanchored refits are not made: " << fr["fine"].dump(2);
    EXPECT_FALSE(fr["fine"].contains("stop_refit_lower_order"));
    ASSERT_TRUE(fr["fine"].contains("stop_refit_anchored")) << fr["fine"].dump(2);
    const auto& an = fr["fine"]["stop_refit_anchored"];
    std::printf("stop fragment %zu: %s\n", k, an["why"].get<std::string>().c_str());
    EXPECT_TRUE(an["kept"].get<bool>()) << an.dump(2);
    EXPECT_EQ(an["why"].get<std::string>().rfind("kept: held to its neighbours at both ends", 0), 0u) << an.dump(2);
    EXPECT_EQ(an["anchors_on"], "the stop's points");
    EXPECT_GT(an["anchors"].get<std::size_t>(), 100u);
    EXPECT_EQ(an["neighbour_window_s"].get<double>(), opts.fine.stop_neighbour_window_s);
    const auto& motion = fr["fine"]["motion"];
    EXPECT_EQ(motion["model"], "knots") << "the kept fit is the one reported";
    // Knots every 2 s over the stop and its neighbours' 4 s either side.
    const double span = 2.0 * motion["half_duration_s"].get<double>();
    EXPECT_NEAR(motion["knot_s"].get<double>(), 2.0, 0.2);
    EXPECT_EQ(motion["knots"].get<std::size_t>(), static_cast<std::size_t>(std::ceil(span / 2.0 - 1e-9)) + 1) << motion.dump(2);
    EXPECT_GT(motion["start_to_end_shift_m"].get<double>(), 0.0);
    // The stand: recorded within the stop, blind along the heading the platform drove in.
    ASSERT_TRUE(an.contains("blind_along_heading")) << an.dump(2);
    const auto& blind = an["blind_along_heading"];
    ASSERT_EQ(blind["stands"].size(), 1u) << blind.dump(2);
    const auto& t = blind["stands"][0]["gps_time"];
    EXPECT_GE(t[0].get<double>(), fr["gps_time"][0].get<double>());
    EXPECT_LE(t[1].get<double>(), fr["gps_time"][1].get<double>());
    EXPECT_GT(t[1].get<double>() - t[0].get<double>(), 20.0) << "the 25 s stop";
    EXPECT_GT(blind["points"].get<std::size_t>(), 100u);
    EXPECT_NE(fr["transform"], pf["transform"]);
    // Held lightly (fine.stop_anchor_weight 10): the neighbours' seconds in the fit place its
    // ends, the anchors only steady them; how far it lies from the neighbours' fits is reported.
    for (std::size_t side = 0; side < 2; ++side) {
      ASSERT_TRUE(an["end_gap_m"][side].is_number()) << an.dump(2);
      EXPECT_LT(an["end_gap_m"][side].get<double>(), 0.05) << an.dump(2);
    }
  }
  EXPECT_EQ(stops, 1);
  print_stop_excess(r);
  // Against the truth: the refit brings the stop's fragment to within a third of the first
  // fit's excess above its floor (2.8 mm against 9.1 since the first fit of a 40 s fragment runs on knots; 9.0 before).
  auto ev = sim::evaluate_report(r.sim_dir, r.rep), ev_plain = sim::evaluate_report(r.sim_dir, r.plain);
  ASSERT_TRUE(ev.ok() && ev_plain.ok());
  for (std::size_t k = 0; k < frags.size(); ++k)
    if (frags[k]["ssc"]["holds_stop"].get<bool>()) {
      const double refit = (*ev)["fragments"][k]["excess_m"].get<double>(), first = (*ev_plain)["fragments"][k]["excess_m"].get<double>();
      EXPECT_LT(refit, 0.004) << k;
      EXPECT_LT(refit, first / 2.0) << k;
    }
}

TEST(Register, AStopHeldAtOneEndIsLeftToThePoles) {
  // The stop opens the tiny drive: held at its one join, its other end is free, and always kept
  // (anchors on the neighbour's side, its 2 s fitted too) it would land 23 mm above its floor
  // (the first fit: 11.7). There the poles choose, as without fine.stop_anchored_always, among
  // the unanchored refits made as well.
  pipeline::RegisterOptions opts;
  opts.fine.stop_anchored_always = true;
  opts.fine.stop_neighbour_window_s = 2.0;
  opts.fine.stop_anchor_neighbour_side = true;  // held at the neighbour's points by its join
  test::TempDir tmp;
  const StopRuns r = register_tiny_stop(tmp, 140.0, 0.35, opts);  // the tiny preset's street and stop
  const auto& frags = r.rep["fragments"];
  int stops = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& fr = frags[k];
    if (!fr["ssc"]["holds_stop"].get<bool>()) continue;
    ++stops;
    ASSERT_TRUE(k == 0 || k + 1 == frags.size()) << "the stop opens or closes the drive";
    ASSERT_TRUE(fr["fine"].contains("stop_refit") && fr["fine"].contains("stop_refit_anchored")) << fr["fine"].dump(2);
    const auto& an = fr["fine"]["stop_refit_anchored"];
    std::printf("stop fragment %zu: %s\n", k, an["why"].get<std::string>().c_str());
    EXPECT_EQ(an["anchors_on"], "the neighbours' points");
    EXPECT_GT(an["anchors"].get<std::size_t>(), 100u);
    EXPECT_GT(fr["fine"]["stop_refit"]["points"].get<std::size_t>(), r.plain["fragments"][k]["static_points"].get<std::size_t>() / 2)
        << "its points and its neighbour's seconds";
    EXPECT_EQ(an["kept"].get<bool>(), an["poles_say"].get<bool>()) << an.dump(2);
    EXPECT_EQ(an["why"].get<std::string>().find("held to its neighbours at both ends"), std::string::npos) << an.dump(2);
  }
  EXPECT_EQ(stops, 1);
}

TEST(Register, AFragmentLongerThanOneDriftRateIsFittedOnKnotsWithoutTreesAndCars) {
  // The street preset (seed 2) standing 60 s at its traffic light: SSC grows one fragment over
  // the stand (the standing scanner rescans one profile), longer than fine.max_drift_span_s. It
  // used to stay rigid, fitted on its voxels, where 55 s of standing weigh as much as a few
  // metres of driving; now it drifts on knots every fine.long_knot_s, on its points without the
  // trees and passing cars the stand records for a minute, and its transform is the rigid
  // summary of its recorded points. Measured: 0.07 mm above its floor, 12.2 mm rigid.
  pipeline::RegisterOptions opts;
  ASSERT_EQ(opts.fine.long_knot_s, 2.0) << "the default";
  ASSERT_TRUE(opts.fine.long_static_filter) << "the default";
  ASSERT_FALSE(opts.fine.long_blind_heading) << "the default";
  ASSERT_FALSE(opts.geometric_filter) << "the default: the drive is not filtered as a whole";
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("street", 2);
  cfg.stop_s = 60.0;
  ASSERT_TRUE(sim::write_drive(cfg, sim_dir).ok());
  auto ref = reference_of(sim_dir, opts);  // one index for both runs (as the daemon serves it)
  ASSERT_TRUE(ref.ok()) << ref.status().to_string();
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("out"), *ref};
  auto rep = pipeline::register_drive(in, opts);
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  pipeline::RegisterOptions rigid = opts;
  rigid.fine.long_knot_s = 0.0;
  in.out_dir = tmp.path("rigid");
  auto before = pipeline::register_drive(in, rigid);
  ASSERT_TRUE(before.ok()) << before.status().to_string();
  auto ev = sim::evaluate_report(sim_dir, *rep), ev_rigid = sim::evaluate_report(sim_dir, *before);
  ASSERT_TRUE(ev.ok() && ev_rigid.ok());
  const auto& frags = (*rep)["fragments"];
  ASSERT_EQ(frags.size(), (*before)["fragments"].size());
  int long_ones = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& fr = frags[k];
    const auto& pf = (*before)["fragments"][k];
    const double span = fr["gps_time"][1].get<double>() - fr["gps_time"][0].get<double>();
    if (span <= opts.fine.max_drift_span_s) {
      EXPECT_EQ(fr["transform"], pf["transform"]) << "fragment " << k << " is not a long one";
      EXPECT_FALSE(fr["fine"].contains("long_fit"));
      continue;
    }
    ++long_ones;
    EXPECT_FALSE(fr["ssc"]["holds_stop"].get<bool>()) << "the stand opens the fragment: no stop's refits";
    EXPECT_EQ(pf["fine"]["motion"]["model"], "rigid") << pf["fine"]["motion"].dump(2);
    const auto& motion = fr["fine"]["motion"];
    ASSERT_EQ(motion["model"], "knots") << fr["fine"].dump(2);
    EXPECT_NEAR(motion["knot_s"].get<double>(), 2.0, 0.2);
    EXPECT_GE(motion["knots"].get<std::size_t>(), static_cast<std::size_t>(span / 2.0)) << motion.dump(2);
    ASSERT_TRUE(fr["fine"].contains("long_fit")) << fr["fine"].dump(2);
    const auto& lf = fr["fine"]["long_fit"];
    EXPECT_TRUE(lf["static_filter"].get<bool>()) << lf.dump(2);
    EXPECT_GT(lf["removed_far_from_reference"].get<std::size_t>() + lf["removed_scattered"].get<std::size_t>(), 1000u) << lf.dump(2);
    EXPECT_LT(lf["points"].get<std::size_t>(), fr["points"].get<std::size_t>());
    const double now = (*ev)["fragments"][k]["excess_m"].get<double>(), was = (*ev_rigid)["fragments"][k]["excess_m"].get<double>();
    std::printf("long fragment %zu (%.0f s): %.2f mm above its floor, %.2f mm rigid\n", k, span, 1e3 * now, 1e3 * was);
    EXPECT_LT(now, 0.002) << k;
    EXPECT_LT(now, was / 4.0) << k;
  }
  EXPECT_EQ(long_ones, 1);
  // The user is told which fragment stood, and what that leaves uncertain.
  bool said = false;
  for (const auto& w : pipeline::outcome_warnings(*rep)) said = said || w.rfind("fragment 2 stood for 30 s or more", 0) == 0;
  EXPECT_TRUE(said);
}

TEST(Register, AFragmentGrownPastOneFrameWithoutAStandDriftsOnKnots) {
  // The street preset (seed 1): SSC grows two fragments to 20 s, one through the U-turn, where
  // the drift jumps at the simulated loop closure, and the drive's last. Over 20 s a single
  // drift rate misses the drift's bends; longer than fine.long_from_s and without a stand,
  // they now drift on knots as a long stand does. Measured: the corrected cloud's RMS over
  // them 13.72 -> 6.17 and 6.11 -> 1.70 mm, above the floor 0.19 -> 0.16 and 0.03 -> 0.01 mm.
  pipeline::RegisterOptions opts;
  ASSERT_EQ(opts.fine.long_from_s, 15.0) << "the default";
  ASSERT_GT(opts.fine.long_knot_s, 0.0) << "the default";
  opts.quality = false;  // the fits and the corrected cloud only
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("street", 1), sim_dir).ok());
  auto ref = reference_of(sim_dir, opts);  // one index for both runs (as the daemon serves it)
  ASSERT_TRUE(ref.ok()) << ref.status().to_string();
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("knots"), *ref};
  auto rep = pipeline::register_drive(in, opts);
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  pipeline::RegisterOptions one_rate = opts;
  one_rate.fine.long_knot_s = 0.0;  // the fragments up to fine.max_drift_span_s at one rate, as before
  in.out_dir = tmp.path("rate");
  auto before = pipeline::register_drive(in, one_rate);
  ASSERT_TRUE(before.ok()) << before.status().to_string();
  auto ev = sim::evaluate_report(sim_dir, *rep), ev_rate = sim::evaluate_report(sim_dir, *before);
  auto cc = sim::evaluate_corrected(sim_dir, tmp.path("knots") + "/registered.las", *rep);
  auto cc_rate = sim::evaluate_corrected(sim_dir, tmp.path("rate") + "/registered.las", *before);
  ASSERT_TRUE(ev.ok() && ev_rate.ok() && cc.ok() && cc_rate.ok());
  const auto& frags = (*rep)["fragments"];
  ASSERT_EQ(frags.size(), (*before)["fragments"].size());
  int grown = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto &fr = frags[k], &pf = (*before)["fragments"][k];
    ASSERT_EQ(fr["status"], "ok") << k;
    const double span = fr["gps_time"][1].get<double>() - fr["gps_time"][0].get<double>();
    const bool stood = fr["ssc"]["standing_s"].get<double>() > 0.0;
    if (span <= opts.fine.long_from_s || stood) {
      // A 10 s fragment, or the stop's (its anchored refit held to the same neighbours' fits).
      EXPECT_EQ(fr["transform"], pf["transform"]) << "fragment " << k << " keeps its fit";
      EXPECT_FALSE(fr["fine"].contains("long_fit")) << k;
      continue;
    }
    ++grown;
    EXPECT_LE(span, opts.fine.max_drift_span_s) << k;
    ASSERT_EQ(fr["fine"]["motion"]["model"], "knots") << "fragment " << k << ": " << fr["fine"]["motion"].dump(2);
    EXPECT_EQ(pf["fine"]["motion"]["model"], "linear") << pf["fine"]["motion"].dump(2);
    ASSERT_TRUE(fr["fine"].contains("long_fit")) << k;
    EXPECT_EQ(fr["fine"]["long_fit"]["standing_s"].get<double>(), 0.0);
    const double now = (*cc)["fragment_rms_m"][k].get<double>(), was = (*cc_rate)["fragment_rms_m"][k].get<double>();
    const double excess = (*ev)["fragments"][k]["excess_m"].get<double>(), excess_was = (*ev_rate)["fragments"][k]["excess_m"].get<double>();
    std::printf("fragment %zu (%.0f s, no stand): corrected cloud RMS %.2f mm on knots, %.2f mm at one rate; above its floor %.2f / %.2f mm\n",
                k, span, 1e3 * now, 1e3 * was, 1e3 * excess, 1e3 * excess_was);
    EXPECT_LT(now, 0.6 * was) << k;
    EXPECT_LT(excess, excess_was + 0.0005) << k;
  }
  EXPECT_EQ(grown, 2);
  std::printf("corrected cloud, static points: RMS %.2f mm on knots, %.2f mm at one rate\n", 1e3 * (*cc)["rms_m"].get<double>(),
              1e3 * (*cc_rate)["rms_m"].get<double>());
  EXPECT_LT((*cc)["rms_m"].get<double>(), 0.8 * (*cc_rate)["rms_m"].get<double>());
  EXPECT_LT((*cc)["max_boundary_step_m"].get<double>(), 0.002) << "the knots still meet their neighbours";
}

TEST(Register, AGrownFragmentTooWeaklyConstrainedToDriftIsFittedAsBefore) {
  // The tiny preset (seed 4) with fragments of up to 20 s: its grown fragments see too little
  // along the street to drift (translation information below fine.min_information_for_drift).
  // They are fitted as before the knots, rigid on all their points: on the filtered points
  // alone one moved 9 mm with the three points the filter's verdict changed between a whole
  // and a tiled reference.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 4), sim_dir).ok());
  pipeline::RegisterOptions opts;
  opts.fragmenter.max_duration_s = 20.0;
  opts.quality = false;
  opts.write_cloud = false;
  pipeline::RegisterOptions one_rate = opts;
  one_rate.fine.long_knot_s = 0.0;
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("a"), {}};
  auto rep = pipeline::register_drive(in, opts);
  in.out_dir = tmp.path("b");
  auto before = pipeline::register_drive(in, one_rate);
  ASSERT_TRUE(rep.ok() && before.ok());
  const auto& frags = (*rep)["fragments"];
  ASSERT_EQ(frags.size(), (*before)["fragments"].size());
  int grown_rigid = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& fr = frags[k];
    const double span = fr["gps_time"][1].get<double>() - fr["gps_time"][0].get<double>();
    EXPECT_EQ(fr["transform"], (*before)["fragments"][k]["transform"]) << "fragment " << k;
    EXPECT_FALSE(fr["fine"].contains("long_fit")) << "fragment " << k;
    grown_rigid += span > opts.fine.long_from_s && fr["ssc"]["standing_s"].get<double>() == 0.0 && fr["fine"]["motion"]["model"] == "rigid";
  }
  EXPECT_GE(grown_rigid, 1) << "the case this test is about";
}

TEST(Register, LazDriveAndReferenceGiveTheSameResultAndALazCloud) {
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 4), sim_dir).ok());
  for (const char* f : {"source", "reference"}) {
    const std::string cmd = std::string(SSCREG_CLI) + " convert " + sim_dir + "/" + f + ".las " + sim_dir + "/" + f +
                            ".laz 2>/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << f;
  }
  auto run_cli = [&](const std::string& ext, const std::string& out) {
    const std::string cmd = std::string(SSCREG_CLI) + " register --source " + sim_dir + "/source." + ext +
                            " --reference " + sim_dir + "/reference." + ext + " --out " + out + " >/dev/null 2>&1";
    return std::system(cmd.c_str());
  };
  ASSERT_EQ(run_cli("las", tmp.path("las")), 0);
  ASSERT_EQ(run_cli("laz", tmp.path("laz")), 0);
  const auto a = nlohmann::json::parse(test::read_file(tmp.path("las") + "/report.json"));
  const auto b = nlohmann::json::parse(test::read_file(tmp.path("laz") + "/report.json"));
  EXPECT_EQ(a["outputs"]["cloud"], "registered.las");
  EXPECT_EQ(b["outputs"]["cloud"], "registered.laz");
  ASSERT_EQ(a["fragments"].size(), b["fragments"].size());
  for (std::size_t k = 0; k < a["fragments"].size(); ++k)
    EXPECT_EQ(a["fragments"][k]["transform"], b["fragments"][k]["transform"]) << "fragment " << k;
  // The corrected drive: the same points, compressed.
  auto las = io::read_cloud(tmp.path("las") + "/registered.las");
  auto laz = io::read_cloud(tmp.path("laz") + "/registered.laz");
  ASSERT_TRUE(las.ok() && laz.ok()) << laz.status().to_string();
  ASSERT_EQ(las->size(), laz->size());
  for (std::size_t i = 0; i < las->size(); i += 37) {
    ASSERT_LT((las->absolute(i) - laz->absolute(i)).norm(), 1e-6) << i;
    ASSERT_EQ(las->gps_time[i], laz->gps_time[i]);
  }
  EXPECT_LT(std::filesystem::file_size(tmp.path("laz") + "/registered.laz"),
            std::filesystem::file_size(tmp.path("las") + "/registered.las") / 4);
}

TEST(Register, DriveFarOffItsGeoreferenceIsRecoveredByTheCoarseStage) {
  // The tiny drive turned by 25 deg and shifted by 42 m (the coarse preset's offset): the
  // drive-level coarse registration gives every fragment its prior; with the coarse stage
  // off the same drive fails.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("tiny", 5);
  cfg.global_offset = true;
  ASSERT_TRUE(sim::write_drive(cfg, sim_dir).ok());
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("out"), {}};
  pipeline::RegisterOptions opts;
  opts.fragmenter.max_duration_s = 20.0;
  auto rep = pipeline::register_drive(in, opts);
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  const auto& dc = (*rep)["summary"]["drive_coarse"];
  EXPECT_TRUE(dc["applied"].get<bool>());
  EXPECT_EQ(dc["chosen"], "coarse") << dc.dump();
  EXPECT_LT(dc["identity_overlap"].get<double>(), 0.2);
  auto ev = sim::evaluate_report(sim_dir, *rep);
  ASSERT_TRUE(ev.ok()) << ev.status().to_string();
  for (const auto& r : (*ev)["fragments"]) {
    EXPECT_EQ(r["status"], "ok");
    EXPECT_GT(r["identity_m"].get<double>(), 10.0);
    EXPECT_LT(r["error_m"].get<double>(), 0.05) << ev->dump(2);
  }
  // The corrected cloud has no step at the fragments' boundaries, turned 25 deg as it came: the
  // step compares the errors either side, not the corrections (which grow with the distance
  // from the turn's centre, and read decimetres apart here).
  auto corrected = sim::evaluate_corrected(sim_dir, in.out_dir + "/registered.las", *rep);
  ASSERT_TRUE(corrected.ok()) << corrected.status().to_string();
  EXPECT_LT((*corrected)["max_boundary_step_m"].get<double>(), 0.002) << corrected->dump();

  // The drift the report states does not depend on how far off the drive arrived: the same
  // drive georeferenced drifts at the same rate (the shift rate is taken at the fragment's
  // centroid placed in the reference's frame, not at the delivered one, 42 m away).
  {
    const std::string twin_dir = tmp.path("twin");
    ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 5), twin_dir).ok());
    pipeline::RegisterInput tin{twin_dir + "/source.las", {twin_dir + "/reference.las"}, twin_dir + "/trajectory.csv",
                                tmp.path("twin-out"), {}};
    auto twin = pipeline::register_drive(tin, opts);
    ASSERT_TRUE(twin.ok()) << twin.status().to_string();
    int compared = 0;
    for (const auto& f : (*rep)["fragments"])
      for (const auto& g : (*twin)["fragments"]) {
        const auto& mf = f["fine"]["motion"];
        const auto& mg = g["fine"]["motion"];
        if (std::abs(f["gps_time"][0].get<double>() - g["gps_time"][0].get<double>()) > 0.1 ||
            std::abs(f["gps_time"][1].get<double>() - g["gps_time"][1].get<double>()) > 0.1 || mf["model"] != "linear" ||
            mg["model"] != "linear")
          continue;
        ++compared;
        Eigen::Vector3d d;
        for (int a = 0; a < 3; ++a) d[a] = mf["shift_rate_m_per_s"][a].get<double>() - mg["shift_rate_m_per_s"][a].get<double>();
        // The twins' fits differ by up to 1.1 mm/s (other lattices); taken at the delivered
        // centroid the rates differed by up to 3.6 mm/s.
        EXPECT_LT(d.norm(), 1.5e-3) << "fragment " << f["index"];
        // So do the uncertainty and the Hessian's modes, taken about the centroid where the fit
        // places it: about the delivered one, 42 m away, the rotation's uncertainty times that
        // lever swelled the shift's (the height's standard deviation 5-20 times the twin's).
        const auto &uf = f["fine"]["uncertainty"], &ug = g["fine"]["uncertainty"];
        for (int a = 0; a < 3; ++a) {
          const double sf = uf["std_translation_m"][a].get<double>(), sg = ug["std_translation_m"][a].get<double>();
          EXPECT_LT(std::max(sf, sg) / std::min(sf, sg), 1.5) << "fragment " << f["index"] << " axis " << a << ": " << sf << " " << sg;
        }
        const double rf = f["fine"]["translation_information_ratio"].get<double>(),
                     rg = g["fine"]["translation_information_ratio"].get<double>();
        EXPECT_LT(std::max(rf, rg) / std::min(rf, rg), 1.3) << "fragment " << f["index"];
        EXPECT_EQ(f["fine"]["degenerate_eigen_directions"], g["fine"]["degenerate_eigen_directions"]) << "fragment " << f["index"];
      }
    EXPECT_GE(compared, 1) << "the twin cuts at least one fragment alike";
  }

  in.out_dir = tmp.path("off");
  opts.coarse.mode = pipeline::CoarseStageOptions::Mode::kOff;
  auto off = pipeline::register_drive(in, opts);
  ASSERT_TRUE(off.ok()) << off.status().to_string();
  auto ev_off = sim::evaluate_report(sim_dir, *off);
  ASSERT_TRUE(ev_off.ok());
  EXPECT_GT((*ev_off)["summary"]["error_mean_m"].get<double>(), 1.0) << "without coarse the drive cannot be registered";

  // The geometric static-structure filter tests "near the reference" where the drive prior
  // puts the drive: run before it, it would drop nearly every point as not in the reference.
  in.out_dir = tmp.path("filtered");
  opts.coarse.mode = pipeline::CoarseStageOptions::Mode::kAuto;
  opts.geometric_filter = true;
  auto filtered = pipeline::register_drive(in, opts);
  ASSERT_TRUE(filtered.ok()) << filtered.status().to_string();
  const auto& sum = (*filtered)["summary"];
  ASSERT_TRUE(sum["geometric_filter"]["applied"].get<bool>()) << sum.dump();
  EXPECT_LT(sum["geometric_filter"]["removed_far_from_reference"].get<double>(), 0.2 * sum["source_points"].get<double>())
      << sum.dump();
  auto ev_f = sim::evaluate_report(sim_dir, *filtered);
  ASSERT_TRUE(ev_f.ok()) << ev_f.status().to_string();
  for (const auto& r : (*ev_f)["fragments"]) {
    EXPECT_EQ(r["status"], "ok");
    EXPECT_LT(r["error_m"].get<double>(), 0.05) << ev_f->dump(2);
  }
}

TEST(Register, QualityAgreesWithTheTruthOfTheDeliveredCloudAndFlagsAnUnregisteredFragment) {
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("tiny", 6);
  cfg.max_translation_m = 0.15;  // drift large enough that an uncorrected fragment is visibly off
  ASSERT_TRUE(sim::write_drive(cfg, sim_dir).ok());
  auto sim = sim::load_truth(sim_dir);
  ASSERT_TRUE(sim.ok()) << sim.status().to_string();
  // The quality describes the cloud as written: each fragment moved by its drifting pose (the
  // default), or by its transform as it is (piecewise). Checked against the truth of the
  // points as registered.las holds them.
  nlohmann::json rep;
  for (const auto mode : {drift::ApplyMode::kDrift, drift::ApplyMode::kPiecewise}) {
    SCOPED_TRACE(drift::apply_mode_name(mode));
    const std::string out = tmp.path(std::string("out-") + drift::apply_mode_name(mode));
    pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", out, {}};
    pipeline::RegisterOptions opts;
    opts.fragmenter.max_duration_s = 20.0;
    opts.apply = mode;
    auto r = pipeline::register_drive(in, opts);
    ASSERT_TRUE(r.ok()) << r.status().to_string();
    auto corrected = sim::evaluate_corrected(*sim, out + "/registered.las", *r);
    ASSERT_TRUE(corrected.ok()) << corrected.status().to_string();
    const auto& checks = (*corrected)["fragment_quality_check"];
    ASSERT_EQ(checks.size(), (*r)["fragments"].size());
    for (const auto& c : checks) {
      ASSERT_TRUE(c.is_object()) << corrected->dump();
      EXPECT_GE(c["patches"].get<int>(), 20);
      EXPECT_LT(c["agreement_m"].get<double>(), 0.003) << c.dump();
    }
    EXPECT_GE(checks.size(), 2u);
    for (const auto& f : (*r)["fragments"]) EXPECT_EQ(f["quality"]["verdict"], "good") << f["quality"]["why"];
    // The rigid transforms' check (evaluate_report) only where they are what was written.
    auto ev = sim::evaluate_report(*sim, *r);
    ASSERT_TRUE(ev.ok());
    for (const auto& f : (*ev)["fragments"]) EXPECT_EQ(f.contains("quality_check"), mode == drift::ApplyMode::kPiecewise);
    // Its summary says nothing where it checked nothing (not an agreement of 0).
    EXPECT_EQ((*ev)["summary"]["quality_agreement_max_m"].is_null(), mode != drift::ApplyMode::kPiecewise);
    if (mode == drift::ApplyMode::kDrift) rep = std::move(*r);
  }
  auto ev = sim::evaluate_report(*sim, rep);
  ASSERT_TRUE(ev.ok());

  // The fragment the drive put farthest off, left there (identity): flagged bad.
  std::size_t worst = 0;
  for (std::size_t k = 0; k < (*ev)["fragments"].size(); ++k)
    if ((*ev)["fragments"][k]["identity_m"].get<double>() > (*ev)["fragments"][worst]["identity_m"].get<double>()) worst = k;
  auto origin = reference::ReferenceIndex::origin_for_files({sim_dir + "/reference.las"});
  ASSERT_TRUE(origin.ok());
  auto ref = reference::ReferenceIndex::build({sim_dir + "/reference.las"}, *origin);
  auto src = io::read_cloud(sim_dir + "/source.las");
  ASSERT_TRUE(ref.ok() && src.ok());
  src->rebase((*ref)->origin());
  const auto& f0 = rep["fragments"][(*ev)["fragments"][worst]["index"].get<std::size_t>()];
  std::vector<Eigen::Vector3f> pts;
  for (std::size_t i = 0; i < src->size(); ++i)
    if (src->gps_time[i] >= f0["gps_time"][0].get<double>() && src->gps_time[i] < f0["gps_time"][1].get<double>() &&
        (src->classification.empty() || src->classification[i] <= 1 || src->classification[i] == 2 || src->classification[i] == 6))
      pts.push_back(src->xyz[i]);
  fine::KdTree tree(pts);
  const auto& sd = f0["quality"]["street_direction"];
  const auto q = quality::fragment_quality({&pts, &tree}, {&(*ref)->points(), &(*ref)->tree()},
                                           Eigen::Vector3d(sd[0], sd[1], sd[2]), (*ref)->origin());
  EXPECT_EQ(q["verdict"], "bad") << q["mean_abs_m"] << " " << q["axes"].dump() << " identity error "
                                 << (*ev)["fragments"][worst]["identity_m"];
  EXPECT_GT(q["mean_abs_m"].get<double>(), 3 * f0["quality"]["mean_abs_m"].get<double>());
}

TEST(Register, FragmentsWithTooLittleToRegisterOnAreFailedWithTheirReason) {
  // The tiny drive with a long park (no facades) cut into fixed 10 s fragments: some hold
  // mostly park (the paper's case against fixed intervals).
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("tiny", 7);
  cfg.park_from = 0.2;
  cfg.park_to = 0.8;
  ASSERT_TRUE(sim::write_drive(cfg, sim_dir).ok());
  auto run = [&](const std::string& out, std::size_t min_planar_voxels, double max_std_m) {
    pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path(out), {}};
    pipeline::RegisterOptions opts;
    EXPECT_TRUE(pipeline::apply_job_flags({"fixed:10", "auto", false, "", ""}, opts).ok());
    opts.min_planar_voxels = min_planar_voxels;
    opts.max_translation_std_m = max_std_m;
    opts.quality = false;
    opts.write_cloud = false;
    return pipeline::register_drive(in, opts);
  };
  const pipeline::RegisterOptions defaults;
  auto unchecked = run("unchecked", 0, 1e9);
  auto checked = run("checked", defaults.min_planar_voxels, defaults.max_translation_std_m);
  ASSERT_TRUE(checked.ok() && unchecked.ok()) << checked.status().to_string();
  auto ev = sim::evaluate_report(sim_dir, *unchecked);
  ASSERT_TRUE(ev.ok());
  const auto& fu = (*unchecked)["fragments"];
  const auto& fc = (*checked)["fragments"];
  ASSERT_EQ(fu.size(), fc.size());
  std::size_t flagged = 0;
  for (std::size_t k = 0; k < fc.size(); ++k) {
    EXPECT_EQ(fu[k]["status"], "ok") << "nothing else fails here";
    const bool few = fu[k]["fine"]["planar_voxels"].get<std::size_t>() < defaults.min_planar_voxels;
    EXPECT_EQ(fc[k]["status"] == "failed", few) << "fragment " << k;
    if (!few) continue;
    ++flagged;
    const std::string why = fc[k]["reason"];
    EXPECT_NE(why.find("too few planar voxels"), std::string::npos) << why;
    // Its transform comes from the registered fragments nearest in time, named.
    std::ptrdiff_t a = static_cast<std::ptrdiff_t>(k) - 1, b = static_cast<std::ptrdiff_t>(k) + 1;
    while (a >= 0 && fc[static_cast<std::size_t>(a)]["status"] != "ok") --a;
    while (b < static_cast<std::ptrdiff_t>(fc.size()) && fc[static_cast<std::size_t>(b)]["status"] != "ok") ++b;
    const std::string from = a >= 0 && b < static_cast<std::ptrdiff_t>(fc.size())
                                 ? fmt::format("interpolated in time between fragments {} and {}", a, b)
                                 : a >= 0 ? fmt::format("transform of fragment {}, the last registered one", a)
                                          : fmt::format("transform of fragment {}, the first registered one", b);
    EXPECT_NE(why.find(from), std::string::npos) << why;
    EXPECT_GT((*ev)["fragments"][k]["excess_m"].get<double>(), 0.01) << "left to itself fragment " << k << " is far off";
  }
  EXPECT_GE(flagged, 1u) << "a park fragment is flagged";
  EXPECT_LT(flagged, fc.size()) << "fragments with facades are not";

  // The shift criterion: a fragment whose weakest translation standard deviation (the report's
  // uncertainty) exceeds the limit is failed and says so, the others are not.
  const double limit = 0.002;
  auto strict = run("strict", 0, limit);
  ASSERT_TRUE(strict.ok());
  std::size_t undetermined = 0;
  for (std::size_t k = 0; k < fc.size(); ++k) {
    const auto& f = (*strict)["fragments"][k];
    const bool over = f["fine"]["uncertainty"]["weakest_translation_std_m"].get<double>() > limit;
    EXPECT_EQ(f["status"] == "failed", over) << "fragment " << k;
    if (!over) continue;
    ++undetermined;
    EXPECT_NE(f["reason"].get<std::string>().find("the shift is not determined"), std::string::npos) << f["reason"];
  }
  EXPECT_GE(undetermined, 1u);
  EXPECT_LT(undetermined, fc.size());

  // Voxels that never hold enough points (a sparse cloud against the paper's 100 per 1 m voxel):
  // the reason says so and names the setting.
  {
    pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("sparse"), {}};
    pipeline::RegisterOptions opts;
    opts.quality = false;
    opts.write_cloud = false;
    opts.fine.voxels.min_points = std::size_t(1) << 30;
    auto sparse = pipeline::register_drive(in, opts);
    ASSERT_TRUE(sparse.ok()) << sparse.status().to_string();
    for (const auto& f : (*sparse)["fragments"]) {
      EXPECT_EQ(f["status"], "failed");
      const std::string why = f["reason"];
      EXPECT_NE(why.find("too few planar points (0): none of the "), std::string::npos) << why;
      EXPECT_NE(why.find("voxels of 1 m holding fragment points holds 1073741824 points of both clouds"), std::string::npos) << why;
      EXPECT_NE(why.find("planar_voxels.min_points"), std::string::npos) << why;
    }
  }

  // No fragment registered (a planar-voxel floor none reaches): the job still finishes, every
  // fragment is left as delivered and says so rather than naming neighbours it does not have.
  auto none = run("none", std::size_t(1) << 30, 1e9);
  ASSERT_TRUE(none.ok()) << none.status().to_string();
  ASSERT_EQ((*none)["fragments"].size(), fc.size());
  for (const auto& f : (*none)["fragments"]) {
    EXPECT_EQ(f["status"], "failed");
    EXPECT_NE(f["reason"].get<std::string>().find("no fragment of the drive was registered: left as delivered (identity)"),
              std::string::npos)
        << f["reason"];
    const auto T = f["transform"].get<std::vector<double>>();
    for (std::size_t i = 0; i < 16; ++i) EXPECT_EQ(T[i], i % 5 == 0 ? 1.0 : 0.0) << "element " << i;
  }
}

TEST(Register, OutlierRemovalTakesReturnsFromTheAirOutOfTheFitAndStillWritesThem) {
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("tiny", 8);
  cfg.noise_returns = 0.01;
  ASSERT_TRUE(sim::write_drive(cfg, sim_dir).ok());
  auto sim = sim::load_truth(sim_dir);
  ASSERT_TRUE(sim.ok());
  const auto noise_class = sim::asprs_class(sim::Label::kNoise);
  const auto noise = static_cast<std::size_t>(std::count(sim->truth.classification.begin(), sim->truth.classification.end(), noise_class));
  ASSERT_GT(noise, 1000u);
  pipeline::RegisterOptions opts;
  opts.quality = false;
  opts.remove_outliers = true;
  const std::string out = tmp.path("out");
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", out, {}};
  auto rep = pipeline::register_drive(in, opts);
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  const auto& o = (*rep)["summary"]["outliers"];
  EXPECT_EQ(o["applied"], true);
  EXPECT_EQ(o["test"], "local");
  // Most air returns found, few surface points taken with them (bench_outliers has the split).
  const auto removed = o["removed"].get<std::size_t>();
  EXPECT_GT(removed, noise / 2) << o.dump();
  EXPECT_LT(removed, 2 * noise) << o.dump();
  EXPECT_EQ((*rep)["summary"]["static_points"].get<std::size_t>(), sim->recorded.size() - removed);
  auto reg = io::read_cloud(out + "/registered.las");
  ASSERT_TRUE(reg.ok());
  EXPECT_EQ(reg->size(), sim->recorded.size()) << "removed from the fit, not from the output";
  auto ev = sim::evaluate_report(*sim, *rep);
  ASSERT_TRUE(ev.ok());
  for (const auto& f : (*ev)["fragments"]) EXPECT_LT(f["excess_m"].get<double>(), 0.01) << f.dump();
}

// A drive with ASPRS classes registers on its static classes (ground, building, unclassified)
// alone, and still writes every point with its class.
TEST(Register, AClassifiedDriveRegistersOnItsStaticClassesAndWritesEveryPoint) {
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  auto cfg = *sim::preset("tiny", 8);
  cfg.classify_source = true;
  ASSERT_TRUE(sim::write_drive(cfg, sim_dir).ok());
  auto src = io::read_cloud(sim_dir + "/source.las");
  ASSERT_TRUE(src.ok());
  const auto is_static = [](std::uint8_t c) { return c <= 2 || c == 6 || c == 11; };
  const auto static_points = static_cast<std::size_t>(std::count_if(src->classification.begin(), src->classification.end(), is_static));
  ASSERT_LT(static_points, src->size() * 95 / 100) << "the tiny street has cars, pedestrians and trees";
  ASSERT_GT(static_points, src->size() / 2);
  pipeline::RegisterOptions opts;
  opts.quality = false;
  const std::string out = tmp.path("out");
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", out, {}};
  auto rep = pipeline::register_drive(in, opts);
  ASSERT_TRUE(rep.ok()) << rep.status().to_string();
  EXPECT_EQ((*rep)["summary"]["source_points"].get<std::size_t>(), src->size());
  EXPECT_EQ((*rep)["summary"]["static_points"].get<std::size_t>(), static_points);
  std::size_t per_fragment = 0, all = 0;
  for (const auto& f : (*rep)["fragments"]) {
    per_fragment += f["static_points"].get<std::size_t>();
    all += f["points"].get<std::size_t>();
  }
  EXPECT_EQ(per_fragment, static_points);
  EXPECT_EQ(all, src->size());
  auto reg = io::read_cloud(out + "/registered.las");
  ASSERT_TRUE(reg.ok());
  ASSERT_EQ(reg->size(), src->size());
  EXPECT_EQ(reg->classification, src->classification);
  auto ev = sim::evaluate_report(sim_dir, *rep);
  ASSERT_TRUE(ev.ok()) << ev.status().to_string();
  // On this seed the classes matter: without them (the geometric filter) one fragment is 30 mm
  // above its floor.
  for (const auto& f : (*ev)["fragments"]) EXPECT_LT(f["excess_m"].get<double>(), 0.01) << f.dump();
}

TEST(Register, SmoothCorrectionHasNoStepsAtFragmentBoundaries) {
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 6), sim_dir).ok());
  pipeline::RegisterOptions opts;
  opts.fragmenter.max_duration_s = 20.0;
  opts.quality = false;
  nlohmann::json cc[3];
  const drift::ApplyMode modes[3] = {drift::ApplyMode::kPiecewise, drift::ApplyMode::kSmooth, drift::ApplyMode::kDrift};
  for (int m = 0; m < 3; ++m) {
    opts.apply = modes[m];
    const std::string out = tmp.path(drift::apply_mode_name(modes[m]));
    pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", out, {}};
    auto rep = pipeline::register_drive(in, opts);
    ASSERT_TRUE(rep.ok()) << rep.status().to_string();
    ASSERT_GE((*rep)["fragments"].size(), 3u);
    auto c = sim::evaluate_corrected(sim_dir, out + "/registered.las", *rep);
    ASSERT_TRUE(c.ok()) << c.status().to_string();
    cc[m] = *c;
  }
  EXPECT_GT(cc[0]["max_boundary_step_m"].get<double>(), 0.005) << "piecewise corrections jump at boundaries";
  EXPECT_LT(cc[1]["max_boundary_step_m"].get<double>(), 0.001) << cc[1].dump();
  // Following the drift in time is at least as accurate as holding each fragment rigid.
  EXPECT_LT(cc[1]["rms_m"].get<double>(), 1.02 * cc[0]["rms_m"].get<double>()) << cc[0].dump() << cc[1].dump();
  // The drift correction blends each fragment's pose with its neighbour's at the joins: no step
  // either. (This sparse drive's fragments see too little along the street to drift, all but
  // one stay rigid and take the smooth correction: the same accuracy.)
  EXPECT_LT(cc[2]["max_boundary_step_m"].get<double>(), 0.001) << cc[2].dump();
  EXPECT_LT(cc[2]["rms_m"].get<double>(), 1.02 * cc[1]["rms_m"].get<double>()) << cc[1].dump() << cc[2].dump();
}

TEST(Register, TheCorrectedCloudFollowsEachFragmentsDriftAndTheQualityDescribesItAsWritten) {
  // The street preset (seed 2, one of the drives docs/BENCHMARKS.md measures): its fragments fit
  // a drift, and the default correction, each point by its fragment's drift at its own time,
  // leaves less than 60 % of the smooth correction's error (over 28 street and coarse drives
  // 5.4 mm against 11.1 mean).
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("street", 2), sim_dir).ok());
  // The report's quality (M3C2 at stable patches) describes the cloud as written in either mode:
  // it agrees with the true error of the written points there (measured: 1.1 / 0.9 mm at most,
  // 5.6 / 3.7 when it was measured on the fragments' rigid transforms).
  pipeline::RegisterOptions opts;
  EXPECT_EQ(opts.apply, drift::ApplyMode::kDrift) << "the default";
  nlohmann::json cc[2];
  for (int m = 0; m < 2; ++m) {
    opts.apply = m == 0 ? drift::ApplyMode::kSmooth : drift::ApplyMode::kDrift;
    const std::string out = tmp.path(drift::apply_mode_name(opts.apply));
    pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", out, {}};
    auto rep = pipeline::register_drive(in, opts);
    ASSERT_TRUE(rep.ok()) << rep.status().to_string();
    int drifting = 0;
    for (const auto& f : (*rep)["fragments"]) drifting += f["fine"]["motion"]["model"] != "rigid";
    EXPECT_GE(drifting, 3) << "fragments that fit a drift";
    auto c = sim::evaluate_corrected(sim_dir, out + "/registered.las", *rep);
    ASSERT_TRUE(c.ok()) << c.status().to_string();
    cc[m] = *c;
    EXPECT_LT(c->at("quality_agreement_max_m").get<double>(), 0.002) << c->at("fragment_quality_check").dump();
  }
  std::printf("corrected cloud, static points: smooth mean %.1f / p90 %.1f mm, drift mean %.1f / p90 %.1f mm, step %.2f mm; "
              "quality against the truth at most %.2f / %.2f mm off\n",
              1e3 * cc[0]["mean_m"].get<double>(), 1e3 * cc[0]["p90_m"].get<double>(), 1e3 * cc[1]["mean_m"].get<double>(),
              1e3 * cc[1]["p90_m"].get<double>(), 1e3 * cc[1]["max_boundary_step_m"].get<double>(),
              1e3 * cc[0]["quality_agreement_max_m"].get<double>(), 1e3 * cc[1]["quality_agreement_max_m"].get<double>());
  EXPECT_LT(cc[1]["mean_m"].get<double>(), 0.6 * cc[0]["mean_m"].get<double>()) << cc[0].dump() << cc[1].dump();
  EXPECT_LT(cc[1]["p90_m"].get<double>(), 0.6 * cc[0]["p90_m"].get<double>());
  EXPECT_LT(cc[1]["max_boundary_step_m"].get<double>(), 0.002) << cc[1].dump();
}

TEST(Register, BadInputsAreNamed) {
  test::TempDir tmp;
  test::write_file(tmp.path("bad.las"), "not a las file at all");
  pipeline::RegisterInput in{tmp.path("bad.las"), {tmp.path("bad.las")}, "", tmp.path("out"), {}};
  auto r = pipeline::register_drive(in);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("bad.las"), std::string::npos);
}

TEST(Register, ADriveDeliveredInSeveralFilesRegistersAsOneAndEachFileIsWrittenCorrected) {
  // The tiny drive split into two files point by point (as tiles of a drive interleave in
  // time): registered from both it gives the single file's fragments and transforms, and each
  // file comes back corrected on its own, its points where the single run put them.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  auto drive = io::read_cloud(sim_dir + "/source.las");
  ASSERT_TRUE(drive.ok());
  const auto part = test::split_cloud(*drive, [](std::size_t i) { return static_cast<int>(i % 2); });
  ASSERT_TRUE(io::write_cloud(tmp.path("even.las"), part[0]).ok());
  ASSERT_TRUE(io::write_cloud(tmp.path("odd.las"), part[1]).ok());
  pipeline::RegisterOptions opts;
  opts.quality = false;
  pipeline::RegisterInput one{sim_dir + "/source.las", {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("one"), {}};
  pipeline::RegisterInput split{tmp.path("even.las"), {sim_dir + "/reference.las"}, sim_dir + "/trajectory.csv", tmp.path("split"), {}};
  split.more_sources = {tmp.path("odd.las")};
  auto a = pipeline::register_drive(one, opts), b = pipeline::register_drive(split, opts);
  ASSERT_TRUE(a.ok() && b.ok()) << a.status().to_string() << b.status().to_string();
  EXPECT_EQ((*b)["summary"]["source_points"], (*a)["summary"]["source_points"]);
  EXPECT_EQ((*b)["sources"].size(), 2u);
  EXPECT_EQ((*b)["outputs"]["clouds"], nlohmann::json({"registered-even.las", "registered-odd.las"}));
  ASSERT_EQ((*b)["fragments"].size(), (*a)["fragments"].size());
  for (std::size_t k = 0; k < (*a)["fragments"].size(); ++k) {
    const auto &fa = (*a)["fragments"][k], &fb = (*b)["fragments"][k];
    EXPECT_EQ(fa["gps_time"], fb["gps_time"]);
    EXPECT_EQ(fa["points"], fb["points"]);
    for (std::size_t e = 0; e < 16; ++e)  // the same points in another order: sums rounded otherwise
      EXPECT_NEAR(fa["transform"][e].get<double>(), fb["transform"][e].get<double>(), e % 4 == 3 ? 1e-4 : 1e-7) << k << " " << e;
  }
  auto whole = io::read_cloud(tmp.path("one") + "/registered.las");
  ASSERT_TRUE(whole.ok());
  for (int k = 0; k < 2; ++k) {
    auto got = io::read_cloud(tmp.path("split") + (k == 0 ? "/registered-even.las" : "/registered-odd.las"));
    ASSERT_TRUE(got.ok()) << got.status().to_string();
    ASSERT_EQ(got->size(), part[k].size());
    double worst = 0;
    for (std::size_t i = 0; i < got->size(); ++i) worst = std::max(worst, (got->absolute(i) - whole->absolute(2 * i + k)).norm());
    EXPECT_LT(worst, 0.002) << "file " << k;
  }
  // Two files of one name would write one output: refused before any work.
  pipeline::RegisterInput clash = split;
  clash.more_sources = {tmp.path("sub") + "/even.las"};
  std::filesystem::create_directories(tmp.path("sub"));
  std::filesystem::copy_file(tmp.path("odd.las"), tmp.path("sub") + "/even.las");
  auto c = pipeline::register_drive(clash, opts);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("registered-even.las"), std::string::npos) << c.status().message();
}

TEST(Register, ADriveWithoutItsRecordingTimesIsRefusedByName) {
  // The tiny drive as an export that writes zeros for GPS time: before the check it became one
  // fragment and registered "ok".
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  auto drive = io::read_cloud(sim_dir + "/source.las");
  ASSERT_TRUE(drive.ok());
  std::fill(drive->gps_time.begin(), drive->gps_time.end(), 0.0);
  ASSERT_TRUE(io::write_cloud(tmp.path("zeros.las"), *drive).ok());
  pipeline::RegisterInput in{tmp.path("zeros.las"), {sim_dir + "/reference.las"}, "", tmp.path("out"), {}};
  auto r = pipeline::register_drive(in);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
  for (const char* needle : {"zeros.las", "GPS times within 0.000 s"})
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
}

TEST(Register, ADrivePausedForHalfAnHourRegistersEachSideOnItsOwn) {
  // The tiny drive with its recording paused after 20 s (times and trajectory moved on by
  // 1800 s, the positions as they were): every fragment registers, none holds points from both
  // sides of the pause, and the one before it says so.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  auto drive = io::read_cloud(sim_dir + "/source.las");
  auto traj = io::read_trajectory(sim_dir + "/trajectory.csv");
  ASSERT_TRUE(drive.ok() && traj.ok());
  const double cut = *std::min_element(drive->gps_time.begin(), drive->gps_time.end()) + 20.0;
  for (auto& t : drive->gps_time)
    if (t >= cut) t += 1800.0;
  for (auto& p : traj->poses)
    if (p.time_s >= cut) p.time_s += 1800.0;
  ASSERT_TRUE(io::write_cloud(tmp.path("paused.las"), *drive).ok());
  ASSERT_TRUE(io::write_trajectory_csv(tmp.path("paused.csv"), *traj).ok());
  pipeline::RegisterInput in{tmp.path("paused.las"), {sim_dir + "/reference.las"}, tmp.path("paused.csv"), tmp.path("out"), {}};
  pipeline::RegisterOptions fast;
  fast.quality = false;
  auto r = pipeline::register_drive(in, fast);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  std::size_t at_gap = 0;
  for (const auto& f : (*r)["fragments"]) {
    EXPECT_EQ(f["status"], "ok") << f["reason"];
    const double b = f["gps_time"][0].get<double>(), e = f["gps_time"][1].get<double>();
    const auto& log = f["ssc"]["log"];
    const bool ends_at_gap = !log.empty() && log.back().get<std::string>().find("a recording gap of") != std::string::npos;
    at_gap += ends_at_gap;
    if (ends_at_gap) EXPECT_LT(b, cut) << "the fragment before the pause";
    else EXPECT_TRUE(e <= cut || b >= cut + 1700.0) << "[" << b << ", " << e << ") spans the pause";
  }
  EXPECT_EQ(at_gap, 1u);
  EXPECT_TRUE(std::filesystem::exists(in.out_dir + "/registered.las"));
}

TEST(Register, AReferenceOfAnotherPlaceIsRefusedByName) {
  // The tiny drive's reference moved 3 km east (a tile of the next district) and 40 km (another
  // zone's coordinates): before the checks the first registered every fragment against
  // nothing, "failed", and the second spoke of float32 and the job frame.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  auto ref = io::read_cloud(sim_dir + "/reference.las");
  ASSERT_TRUE(ref.ok());
  for (const double east : {3000.0, 40000.0}) {
    cloud::Cloud moved = *ref;
    moved.origin.x() += east;
    const std::string path = tmp.path(fmt::format("ref-{:.0f}.las", east));
    ASSERT_TRUE(io::write_cloud(path, moved).ok());
    pipeline::RegisterInput in{sim_dir + "/source.las", {path}, "", tmp.path("out"), {}};
    auto r = pipeline::register_drive(in);
    ASSERT_FALSE(r.ok()) << east;
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    const std::string m = r.status().message();
    if (east < 30000.0) {
      EXPECT_NE(m.find("source.las: the drive (x "), std::string::npos) << m;
      EXPECT_NE(m.find("m from the reference (x "), std::string::npos) << m;
    } else {
      EXPECT_NE(m.find("ref-40000.las: a point lies"), std::string::npos) << m;
    }
    EXPECT_NE(m.find("another place, projection or zone"), std::string::npos) << m;
    EXPECT_FALSE(std::filesystem::exists(in.out_dir + "/report.json"));
  }
}

TEST(Register, ATrajectoryOfAnotherTimeConventionIsRefusedByName) {
  // The tiny drive's trajectory with its times moved into adjusted standard GPS time (10^9 s
  // from the drive's week seconds): before the check it was taken, measured no distance and
  // the drive became a single fragment.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  auto traj = io::read_trajectory(sim_dir + "/trajectory.csv");
  ASSERT_TRUE(traj.ok());
  for (auto& p : traj->poses) p.time_s += 3.1e8;
  ASSERT_TRUE(io::write_trajectory_csv(tmp.path("shifted.csv"), *traj).ok());
  pipeline::RegisterInput in{sim_dir + "/source.las", {sim_dir + "/reference.las"}, tmp.path("shifted.csv"), tmp.path("out"), {}};
  auto r = pipeline::register_drive(in);
  ASSERT_FALSE(r.ok());
  for (const char* needle : {"shifted.csv", "week seconds", "adjusted standard GPS time"})
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  EXPECT_FALSE(std::filesystem::exists(in.out_dir + "/report.json"));
  // Its own trajectory is taken, and the report says how it covers the drive.
  in.trajectory = sim_dir + "/trajectory.csv";
  pipeline::RegisterOptions fast;
  fast.quality = false;
  auto ok = pipeline::register_drive(in, fast);
  ASSERT_TRUE(ok.ok()) << ok.status().to_string();
  EXPECT_GT((*ok)["summary"]["trajectory"]["time_coverage"].get<double>(), 0.99);
  EXPECT_EQ((*ok)["summary"]["trajectory"]["near_drive_share"].get<double>(), 1.0);
}

TEST(Register, TheCorrectedCloudDeclaresTheReferencesCrs) {
  // A drive delivered in WGS 84 / UTM 32N against a city reference in ETRS89 / UTM 32N (in
  // Europe the two datums lie some 0.8 m apart by now): the corrected points lie in the
  // reference's frame, so registered.las must declare the reference's CRS, not the drive's.
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  auto drive = io::read_cloud(sim_dir + "/source.las");
  auto ref = io::read_cloud(sim_dir + "/reference.las");
  auto drive_info = io::open_reader(sim_dir + "/source.las");
  auto ref_info = io::open_reader(sim_dir + "/reference.las");
  ASSERT_TRUE(drive.ok() && ref.ok() && drive_info.ok() && ref_info.ok());
  auto declaring = [](io::las::LasHeader h, const char* wkt) {
    io::las::Vlr v;
    v.user_id = "LASF_Projection";
    v.record_id = 2112;
    for (const char* c = wkt; *c; ++c) v.data.push_back(static_cast<std::byte>(*c));
    v.data.push_back(std::byte{0});
    h.vlrs = {v};
    h.global_encoding |= 0x10;
    return h;
  };
  // PROJ's own WKT for the two codes (the test needs PROJ's database, as the product does).
  auto wkt_of = [](std::uint16_t code) {
    io::las::LasHeader h;
    h.vlrs = {test::geotiff_keys({{3072, code}})};  // ProjectedCSTypeGeoKey
    return io::las_crs_declaration(h).wkt;
  };
  const std::string wgs84 = wkt_of(32632), etrs89 = wkt_of(25832);
  ASSERT_FALSE(wgs84.empty());
  ASSERT_FALSE(etrs89.empty());
  const io::las::LasHeader drive_layout = io::las::writable_layout(*(*drive_info)->info().las);
  const io::las::LasHeader ref_layout = io::las::writable_layout(*(*ref_info)->info().las);
  ASSERT_TRUE(io::write_cloud(tmp.path("drive.las"), *drive, test::las_options(declaring(drive_layout, wgs84.c_str()))).ok());
  ASSERT_TRUE(io::write_cloud(tmp.path("ref.las"), *ref, test::las_options(declaring(ref_layout, etrs89.c_str()))).ok());
  pipeline::RegisterOptions fast;
  fast.quality = false;
  auto name_of = [](const std::string& path) {
    auto r = io::open_reader(path);
    return r.ok() && (*r)->info().las ? io::las_crs_declaration(*(*r)->info().las).name : std::string("unreadable");
  };
  pipeline::RegisterInput in{tmp.path("drive.las"), {tmp.path("ref.las")}, sim_dir + "/trajectory.csv", tmp.path("out"), {}};
  auto r = pipeline::register_drive(in, fast);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  const auto& crs = (*r)["summary"]["crs"];
  EXPECT_EQ(crs["drive"]["name"], "WGS 84 / UTM zone 32N");
  EXPECT_EQ(crs["reference"]["name"], "ETRS89 / UTM zone 32N");
  EXPECT_EQ(crs["written"], "the reference's");
  EXPECT_NE(crs["note"].get<std::string>().find("declares 'WGS 84 / UTM zone 32N', the reference 'ETRS89 / UTM zone 32N'"),
            std::string::npos)
      << crs;
  EXPECT_EQ(name_of(in.out_dir + "/registered.las"), "ETRS89 / UTM zone 32N");
  const std::string html = test::read_file(in.out_dir + "/report.html");
  EXPECT_NE(html.find("<b>Notice:</b> the drive declares 'WGS 84 / UTM zone 32N'"), std::string::npos);
  EXPECT_NE(html.find("the corrected cloud is written declaring the reference's"), std::string::npos) << html.substr(0, 3000);
  // The same CRS on both sides: the drive's own records are written, as delivered.
  ASSERT_TRUE(io::write_cloud(tmp.path("ref84.las"), *ref, test::las_options(declaring(ref_layout, wgs84.c_str()))).ok());
  in.references = {tmp.path("ref84.las")};
  in.out_dir = tmp.path("same");
  auto same = pipeline::register_drive(in, fast);
  ASSERT_TRUE(same.ok()) << same.status().to_string();
  EXPECT_EQ((*same)["summary"]["crs"]["written"], "the drive's");
  EXPECT_FALSE((*same)["summary"]["crs"].contains("note"));
  EXPECT_EQ(name_of(in.out_dir + "/registered.las"), "WGS 84 / UTM zone 32N");
}

TEST(Register, ADriveOrAReferenceInFeetIsRefusedByName) {
  // Every length registration uses is in metres: a real MLS delivery in US survey feet (its
  // GeoTIFF keys declare EPSG:2229), as drive or as reference, is refused before any work,
  // naming the file and its unit; with the check off the unit is not what stops it.
  SSCREG_REQUIRE_REAL_DATA();
  test::TempDir tmp;
  const std::string sim_dir = tmp.path("sim");
  ASSERT_TRUE(sim::write_drive(*sim::preset("tiny", 1), sim_dir).ok());
  const std::string feet = test::real_data("mls_certainty3d/certainty3d-color-utm-feet-navd88.las");
  const pipeline::RegisterInput as_drive{feet, {sim_dir + "/reference.las"}, "", tmp.path("out1"), {}};
  const pipeline::RegisterInput as_reference{sim_dir + "/source.las", {feet}, "", tmp.path("out2"), {}};
  for (const auto* in : {&as_drive, &as_reference}) {
    auto r = pipeline::register_drive(*in);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument);
    for (const char* needle : {"certainty3d-color-utm-feet-navd88.las", "US survey foot", "EPSG:2229"})
      EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
    EXPECT_FALSE(std::filesystem::exists(in->out_dir + "/report.json"));
  }
  pipeline::RegisterOptions unchecked;
  unchecked.check_crs_units = false;
  auto r = pipeline::register_drive(as_reference, unchecked);
  // Feet taken for metres: the reference lies 5,600 km from the drive, refused for that.
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message().find("US survey foot"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("from the job frame's origin"), std::string::npos) << r.status().message();
}

}  // namespace
}  // namespace sscreg
