#include "core/report/html_report.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>

#include "core/io/atomic_file.hpp"

namespace sscreg::report {

namespace {

using nlohmann::json;

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

const char* kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

// Tick positions: 1, 2 or 5 times a power of ten, about `n` of them.
std::vector<double> ticks(double lo, double hi, int n = 5) {
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / n, p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = p;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) {
      step = m * p;
      break;
    }
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

std::string num(double v) {
  if (v == 0) return "0";
  const double a = std::abs(v);
  if (a >= 1000 || a < 0.01) return fmt::format("{:.3g}", v);
  return fmt::format("{:.4g}", v);
}

// A chart frame with axes, ticks, labels and title; X()/Y() map data to pixels.
struct Chart {
  double x0, x1, y0, y1;
  int w = 560, h = 260, ml = 64, mr = 16, mt = 28, mb = 44;
  std::string svg;
  double X(double v) const { return ml + (v - x0) / (x1 - x0) * (w - ml - mr); }
  double Y(double v) const { return h - mb - (v - y0) / (y1 - y0) * (h - mt - mb); }
  void open(const std::string& title, const std::string& xlabel, const std::string& ylabel, bool equal = false) {
    if (!(x1 > x0)) x1 = x0 + 1;
    if (!(y1 > y0)) y1 = y0 + 1;
    if (equal) {  // same metres per pixel on both axes
      const double sx = (x1 - x0) / (w - ml - mr), sy = (y1 - y0) / (h - mt - mb), s = std::max(sx, sy);
      const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
      x0 = cx - s * (w - ml - mr) / 2;
      x1 = cx + s * (w - ml - mr) / 2;
      y0 = cy - s * (h - mt - mb) / 2;
      y1 = cy + s * (h - mt - mb) / 2;
    }
    svg += fmt::format("<svg xmlns='http://www.w3.org/2000/svg' width='{}' height='{}' viewBox='0 0 {} {}' class='chart'>", w, h, w, h);
    svg += fmt::format("<text x='{}' y='18' class='title'>{}</text>", ml, esc(title));
    svg += fmt::format("<rect x='{}' y='{}' width='{}' height='{}' class='frame'/>", ml, mt, w - ml - mr, h - mt - mb);
    for (double t : ticks(x0, x1)) {
      svg += fmt::format("<line x1='{0:.1f}' x2='{0:.1f}' y1='{1}' y2='{2}' class='grid'/>", X(t), mt, h - mb);
      svg += fmt::format("<text x='{:.1f}' y='{}' class='tick' text-anchor='middle'>{}</text>", X(t), h - mb + 14, num(t));
    }
    for (double t : ticks(y0, y1)) {
      svg += fmt::format("<line x1='{0}' x2='{1}' y1='{2:.1f}' y2='{2:.1f}' class='grid'/>", ml, w - mr, Y(t));
      svg += fmt::format("<text x='{}' y='{:.1f}' class='tick' text-anchor='end'>{}</text>", ml - 4, Y(t) + 4, num(t));
    }
    if (y0 < 0 && y1 > 0) svg += fmt::format("<line x1='{0}' x2='{1}' y1='{2:.1f}' y2='{2:.1f}' class='zero'/>", ml, w - mr, Y(0));
    svg += fmt::format("<text x='{}' y='{}' class='label' text-anchor='middle'>{}</text>", (ml + w - mr) / 2, h - 8, esc(xlabel));
    svg += fmt::format("<text x='14' y='{}' class='label' text-anchor='middle' transform='rotate(-90 14 {})'>{}</text>",
                       (mt + h - mb) / 2, (mt + h - mb) / 2, esc(ylabel));
  }
  void legend(const std::vector<std::pair<std::string, std::string>>& items) {
    double x = ml + 8;
    for (const auto& [name, colour] : items) {
      svg += fmt::format("<rect x='{:.0f}' y='{}' width='10' height='10' fill='{}'/>", x, mt + 6, colour);
      svg += fmt::format("<text x='{:.0f}' y='{}' class='tick'>{}</text>", x + 14, mt + 15, esc(name));
      x += 24 + 7.0 * static_cast<double>(name.size());
    }
  }
  std::string close() { return svg + "</svg>"; }
};

void range_of(const std::vector<double>& v, double& lo, double& hi, bool include_zero = true) {
  lo = include_zero ? 0.0 : std::numeric_limits<double>::infinity();
  hi = include_zero ? 0.0 : -std::numeric_limits<double>::infinity();
  for (double x : v)
    if (std::isfinite(x)) {
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
  if (!(hi > lo)) {
    lo -= 1;
    hi += 1;
  }
  const double pad = 0.08 * (hi - lo);
  lo -= pad;
  hi += pad;
}

std::string cross(double x, double y, const std::string& colour) {
  return fmt::format("<path d='M{0:.1f} {1:.1f}l8 8m0 -8l-8 8' transform='translate(-4 -4)' stroke='{2}' stroke-width='2'/>", x, y, colour);
}

// The extent of every fragment's path: its south-west corner (ox, oy) and a chart over it
// in metres from there, 5 m of margin. False when the report has no paths.
bool path_chart(const json& frags, int w, int h, Chart& c, double& ox, double& oy) {
  std::vector<double> xs, ys;
  for (const auto& f : frags)
    for (const auto& p : f.value("path", json::array())) {
      xs.push_back(p[0]);
      ys.push_back(p[1]);
    }
  if (xs.empty()) return false;
  ox = *std::min_element(xs.begin(), xs.end());
  oy = *std::min_element(ys.begin(), ys.end());
  c.w = w;
  c.h = h;
  c.x0 = -5;
  c.x1 = *std::max_element(xs.begin(), xs.end()) - ox + 5;
  c.y0 = -5;
  c.y1 = *std::max_element(ys.begin(), ys.end()) - oy + 5;
  return true;
}

// Plan view of the fragments' paths, alternating colours, labelled by index.
std::string plan_view(const json& frags) {
  Chart c;
  double ox, oy;
  if (!path_chart(frags, 760, 420, c, ox, oy)) return "<p>No path in the report.</p>";
  c.open(fmt::format("Fragment layout (plan view, origin E {:.1f} N {:.1f})", ox, oy), "east (m)", "north (m)", true);
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& path = frags[k].value("path", json::array());
    if (path.empty()) continue;
    const bool failed = frags[k].value("status", "ok") != "ok";
    const std::string colour = failed ? "#d62728" : kPalette[k % 2 == 0 ? 0 : 1];
    std::string d;
    for (const auto& p : path) d += fmt::format("{}{:.1f} {:.1f}", d.empty() ? "M" : " L", c.X(p[0].get<double>() - ox), c.Y(p[1].get<double>() - oy));
    c.svg += fmt::format("<path d='{}' fill='none' stroke='{}' stroke-width='4' stroke-linecap='round'><title>fragment {}</title></path>", d,
                         colour, k);
    const auto& mid = path[path.size() / 2];
    c.svg += fmt::format("<text x='{:.1f}' y='{:.1f}' class='tick'>{}</text>", c.X(mid[0].get<double>() - ox) + 6,
                         c.Y(mid[1].get<double>() - oy) - 6, k);
  }
  c.legend({{"fragments (alternating colours)", kPalette[0]}, {"failed", "#d62728"}});
  return c.close();
}

// Per-axis M3C2 bars per fragment, with the per-fragment mean |M3C2| and the overall mean.
std::string m3c2_bars(const json& frags) {
  std::vector<double> all;
  for (const auto& f : frags) {
    if (!f.contains("quality") || !f["quality"].is_object()) continue;
    for (const char* a : {"X", "Y", "Z"}) all.push_back(1000.0 * f["quality"]["axes"][a]["mean_m"].get<double>());
    all.push_back(1000.0 * f["quality"]["mean_abs_m"].get<double>());
  }
  if (all.empty()) return "<p>No quality figures (computed with quality off).</p>";
  Chart c;
  c.w = 760;
  c.x0 = -0.5;
  c.x1 = static_cast<double>(frags.size()) - 0.5;
  range_of(all, c.y0, c.y1);
  c.open("M3C2 on stable patches: mean per axis and fragment", "fragment", "M3C2 (mm)");
  const double bw = (c.X(1) - c.X(0)) * 0.22;
  const char* colours[3] = {"#1f77b4", "#2ca02c", "#9467bd"};
  double overall = 0;
  int n = 0;
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const auto& q = frags[k].value("quality", json());
    if (!q.is_object()) continue;
    int a = 0;
    for (const char* ax : {"X", "Y", "Z"}) {
      const double v = 1000.0 * q["axes"][ax]["mean_m"].get<double>();
      const double x = c.X(static_cast<double>(k)) + (a - 1.5) * bw;
      const double y = std::min(c.Y(v), c.Y(0)), hgt = std::abs(c.Y(v) - c.Y(0));
      c.svg += fmt::format("<rect x='{:.1f}' y='{:.1f}' width='{:.1f}' height='{:.1f}' fill='{}'><title>fragment {} {}: {:.1f} mm ({} patches)</title></rect>",
                           x, y, bw, std::max(hgt, 0.5), colours[a], k, ax, v, q["axes"][ax]["patches"].get<int>());
      ++a;
    }
    const double m = 1000.0 * q["mean_abs_m"].get<double>();
    c.svg += fmt::format("<circle cx='{:.1f}' cy='{:.1f}' r='4' fill='#000'><title>fragment {} mean |M3C2| {:.1f} mm</title></circle>",
                         c.X(static_cast<double>(k)) + 1.7 * bw, c.Y(m), k, m);
    if (q["patches"].get<int>() > 0) {
      overall += m;
      ++n;
    }
  }
  if (n > 0) {
    overall /= n;
    c.svg += fmt::format("<line x1='{0}' x2='{1}' y1='{2:.1f}' y2='{2:.1f}' stroke='#000' stroke-dasharray='6 4'/>", c.ml, c.w - c.mr, c.Y(overall));
    c.svg += fmt::format("<text x='{}' y='{:.1f}' class='tick' text-anchor='end'>overall mean |M3C2| {:.1f} mm</text>", c.w - c.mr - 4,
                         c.Y(overall) - 4, overall);
  }
  c.legend({{"X facades along", colours[0]}, {"Y facades across", colours[1]}, {"Z ground", colours[2]}, {"mean |M3C2|", "#000"}});
  return c.close();
}

struct Param {
  const char* key;
  const char* name;
  double scale;
  const char* unit;
};
const Param kParams[6] = {{"rx_deg", "Rx", 1.0, "deg"}, {"ry_deg", "Ry", 1.0, "deg"}, {"rz_deg", "Rz", 1.0, "deg"},
                          {"tx_m", "tx", 1000.0, "mm"}, {"ty_m", "ty", 1000.0, "mm"}, {"tz_m", "tz", 1000.0, "mm"}};

// One drift parameter along GPS time: SSC (line and dots, labelled by fragment index) and
// fixed intervals (dashed); failed fragments as crosses.
std::string drift_chart(const json& drift, const Param& p, double t_start) {
  const json ssc = drift.value("ssc", json::object()).value("rows", json::array());
  const json fix = drift.contains("fixed") ? drift["fixed"].value("rows", json::array()) : json::array();
  std::vector<double> vs, ts;
  for (const auto* rows : {&ssc, &fix})
    for (const auto& r : *rows) {
      vs.push_back(p.scale * r[p.key].get<double>());
      ts.push_back(r["gps_time_mid"].get<double>() - t_start);
    }
  Chart c;
  c.w = 370;
  c.h = 220;
  range_of(vs, c.y0, c.y1);
  range_of(ts, c.x0, c.x1, false);
  c.open(fmt::format("{} ({})", p.name, p.unit), "GPS time since start (s)", fmt::format("{} ({})", p.name, p.unit));
  auto series = [&](const json& rows, const std::string& colour, bool dashed, bool label) {
    std::string d;
    for (const auto& r : rows)
      d += fmt::format("{}{:.1f} {:.1f}", d.empty() ? "M" : " L", c.X(r["gps_time_mid"].get<double>() - t_start), c.Y(p.scale * r[p.key].get<double>()));
    c.svg += fmt::format("<path d='{}' fill='none' stroke='{}' stroke-width='1.5'{}/>", d, colour, dashed ? " stroke-dasharray='5 3'" : "");
    for (const auto& r : rows) {
      const double x = c.X(r["gps_time_mid"].get<double>() - t_start), y = c.Y(p.scale * r[p.key].get<double>());
      if (r.value("failed", false)) c.svg += cross(x, y, "#d62728");
      else c.svg += fmt::format("<circle cx='{:.1f}' cy='{:.1f}' r='3' fill='{}'/>", x, y, colour);
      if (label) c.svg += fmt::format("<text x='{:.1f}' y='{:.1f}' class='small'>{}</text>", x + 3, y - 4, r["index"].get<int>());
    }
  };
  if (!fix.empty()) series(fix, "#ff7f0e", true, false);
  series(ssc, "#1f77b4", false, true);
  std::vector<std::pair<std::string, std::string>> leg = {{"SSC", "#1f77b4"}};
  if (!fix.empty()) leg.push_back({fmt::format("fixed {} s", drift.value("fixed_interval_s", 0.0)), "#ff7f0e"});
  leg.push_back({"failed (x)", "#d62728"});
  c.legend(leg);
  return c.close();
}

std::string diverging(double v, double m) {
  const double t = m > 0 ? std::clamp(v / m, -1.0, 1.0) : 0.0;  // blue - white - red
  const int r = t > 0 ? 255 : static_cast<int>(255 * (1 + t)), b = t < 0 ? 255 : static_cast<int>(255 * (1 - t));
  const int g = static_cast<int>(255 * (1 - std::abs(t)));
  return fmt::format("#{:02x}{:02x}{:02x}", std::clamp(r, 0, 255), std::clamp(g, 0, 255), std::clamp(b, 0, 255));
}

// The path coloured by one drift component (each fragment's value).
std::string coloured_path(const json& frags, const json& rows, const Param& p) {
  Chart c;
  double ox, oy;
  if (rows.size() != frags.size() || !path_chart(frags, 370, 240, c, ox, oy)) return "";
  double m = 0;
  for (const auto& r : rows) m = std::max(m, std::abs(p.scale * r[p.key].get<double>()));
  c.open(fmt::format("path coloured by {} (scale +-{} {})", p.name, num(m), p.unit), "east (m)", "north (m)", true);
  for (std::size_t k = 0; k < frags.size(); ++k) {
    const double v = p.scale * rows[k][p.key].get<double>();
    std::string d;
    for (const auto& q : frags[k].value("path", json::array()))
      d += fmt::format("{}{:.1f} {:.1f}", d.empty() ? "M" : " L", c.X(q[0].get<double>() - ox), c.Y(q[1].get<double>() - oy));
    c.svg += fmt::format("<path d='{}' fill='none' stroke='#555' stroke-width='7' stroke-linecap='round'/>", d);
    c.svg += fmt::format("<path d='{}' fill='none' stroke='{}' stroke-width='5' stroke-linecap='round'><title>fragment {}: {} = {:.3g} {}</title></path>",
                         d, diverging(v, m), k, p.name, v, p.unit);
  }
  c.legend({{fmt::format("-{}", num(m)), diverging(-m, m)}, {"0", diverging(0, m)}, {fmt::format("+{}", num(m)), diverging(m, m)}});
  return c.close();
}

std::string translation_bars(const json& rows) {
  std::vector<double> v;
  for (const auto& r : rows) v.push_back(1000.0 * r["translation_m"].get<double>());
  if (v.empty()) return "";
  Chart c;
  c.w = 760;
  c.x0 = -0.5;
  c.x1 = static_cast<double>(v.size()) - 0.5;
  range_of(v, c.y0, c.y1);
  c.y0 = 0;
  c.open("Translation of each fragment's correction (magnitude at its centroid)", "fragment", "|t| (mm)");
  const double bw = (c.X(1) - c.X(0)) * 0.6;
  for (std::size_t k = 0; k < v.size(); ++k)
    c.svg += fmt::format("<rect x='{:.1f}' y='{:.1f}' width='{:.1f}' height='{:.1f}' fill='{}'><title>fragment {}: {:.1f} mm</title></rect>",
                         c.X(static_cast<double>(k)) - bw / 2, c.Y(v[k]), bw, c.Y(0) - c.Y(v[k]),
                         rows[k].value("failed", false) ? "#d62728" : "#1f77b4", k, v[k]);
  return c.close();
}

std::string fragment_table(const json& frags) {
  std::string h =
      "<table><tr><th>#</th><th>GPS time (s)</th><th>points</th><th>status</th><th>reason</th><th>coarse</th><th>fine</th>"
      "<th>planar share</th><th>quality</th><th>mean |M3C2| (mm)</th><th>flags</th></tr>";
  for (const auto& f : frags) {
    const auto& fine = f.value("fine", json::object());
    const auto& q = f.value("quality", json());
    std::string flags;
    if (fine.value("weak_translation", false)) flags += "weak translation; ";
    if (q.is_object()) {
      if (q.value("verdict", "") == "bad") flags += "quality: " + q.value("why", "") + "; ";  // which axis, or over all patches
      for (const auto& w : q.value("warnings", json::array())) flags += w.get<std::string>() + "; ";
    }
    const bool ok = f.value("status", "") == "ok";
    h += fmt::format(
        "<tr class='{}'><td>{}</td><td>{:.1f} - {:.1f}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} it, rmse {:.1f} mm</td>"
        "<td>{:.2f}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        ok ? "ok" : "failed", f.value("index", 0), f["gps_time"][0].get<double>(), f["gps_time"][1].get<double>(), f.value("points", 0),
        esc(f.value("status", "")), esc(f.value("reason", "")), esc(f.value("coarse", json::object()).value("method", "")),
        fine.value("iterations", 0), 1000.0 * fine.value("rmse_m", 0.0), fine.value("planar_share", 0.0),
        q.is_object() ? esc(q.value("verdict", "")) : "-", q.is_object() ? fmt::format("{:.1f}", 1000.0 * q.value("mean_abs_m", 0.0)) : "-",
        esc(flags));
  }
  return h + "</table>";
}

}  // namespace

std::string render_html(const json& r) {
  const json frags = r.value("fragments", json::array());
  const json drift = r.value("drift", json::object());
  const json& s = r.value("summary", json::object());
  double t_start = frags.empty() ? 0.0 : frags[0]["gps_time"][0].get<double>();
  std::string h = R"(<!DOCTYPE html><html><head><meta charset="utf-8"><title>sscreg report</title><style>
body{font-family:sans-serif;margin:24px;color:#222;max-width:1200px}
h1{font-size:22px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:3px 6px;text-align:left}
tr.failed{background:#fde0e0}.chart{margin:4px;background:#fff}.title{font-size:13px;font-weight:bold}
.tick{font-size:10px;fill:#333}.small{font-size:8px;fill:#333}.label{font-size:11px;fill:#333}
.frame{fill:none;stroke:#888}.grid{stroke:#eee}.zero{stroke:#999;stroke-dasharray:2 2}.grid6{display:flex;flex-wrap:wrap}
</style></head><body>)";
  h += "<h1>sscreg registration report</h1>";
  h += fmt::format("<p>source <code>{}</code>; schema {}; correction applied: {}</p>", esc(r.value("source", "")), esc(r.value("schema", "")),
                   esc(r.value("apply", "piecewise")));
  const json q = s.value("quality", json::object());
  h += fmt::format(
      "<table><tr><th>fragments</th><th>ok</th><th>failed</th><th>source points</th><th>mean |M3C2| (mm)</th><th>fragments off the reference (bad)</th>"
      "<th>total time (s)</th></tr><tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.1f}</td></tr></table>",
      s.value("fragments", 0), s.value("ok", 0), s.value("failed", 0), s.value("source_points", 0),
      q.contains("mean_abs_m3c2_m") ? fmt::format("{:.1f}", 1000.0 * q["mean_abs_m3c2_m"].get<double>()) : "-",
      q.value("fragments_bad", 0), r.value("timing", json::object()).value("total_s", 0.0));
  // What the reader must know before the figures: a CRS the drive was delivered in other than
  // the reference's, or a drive nothing of which registered.
  const json crs = s.value("crs", json::object());
  std::vector<std::string> notices;
  for (const char* key : {"note", "warning"})
    if (crs.contains(key) && crs[key].is_string()) notices.push_back(crs[key].get<std::string>());
  if (s.value("fragments", 0) > 0 && s.value("ok", 0) == 0)
    notices.push_back("no fragment of the drive was registered: the corrected cloud is the drive as delivered");
  for (const auto& n : notices) h += fmt::format("<p><b>Notice:</b> {}</p>", esc(n));
  if (crs.contains("reference") && crs["reference"].is_object())
    h += fmt::format("<p>CRS: the reference declares {}; the corrected cloud is written declaring {}</p>",
                     esc(crs["reference"].value("name", "")), esc(crs.value("written", "")));
  h += "<h2>Fragment layout</h2>" + plan_view(frags);
  h += "<h2>Quality: M3C2 on stable patches</h2><p>Of each fragment as the corrected cloud holds it. X: facades along the street (across-street error), Y: facades across it "
       "(along-street error), Z: ground (height). Signed means per axis; dots: mean |M3C2| per fragment; dashed: overall.</p>" +
       m3c2_bars(frags);
  h += "<h2>Drift</h2><p>Each fragment's correction (drive to reference: the negative of the drift) at its centroid.</p><div class='grid6'>";
  for (const auto& p : kParams) h += drift_chart(drift, p, t_start);
  h += "</div><h2>Path coloured by each drift component (SSC)</h2><div class='grid6'>";
  const json rows = drift.value("ssc", json::object()).value("rows", json::array());
  for (const auto& p : kParams) h += coloured_path(frags, rows, p);
  h += "</div><h2>Translation magnitude per fragment</h2>" + translation_bars(rows);
  h += "<h2>Fragments</h2>" + fragment_table(frags);
  h += "</body></html>\n";
  return h;
}

Status write_html(const json& report, const std::string& path) {
  std::string html;
  try {
    html = render_html(report);
  } catch (const json::exception& e) {
    // A report edited by hand, or of another version: named, not an abort.
    return invalid_argument("rendering {}: the report lacks a field sscreg.report/1 has, or holds it as another type ({})", path,
                            e.what());
  }
  SSCREG_ASSIGN_OR_RETURN(io::AtomicFile f, io::AtomicFile::create(path));
  SSCREG_TRY(f.write(html));
  return f.commit();
}

}  // namespace sscreg::report
