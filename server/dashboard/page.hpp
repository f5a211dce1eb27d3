#pragma once
/// \file The dashboard page: one self-contained HTML document (inline CSS and JS, no
/// external resources) that polls the /api endpoints with the token from its URL.

namespace sscreg::server {

inline constexpr const char* kDashboardPage = R"HTML(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>sscreg dashboard</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body{font:14px system-ui,sans-serif;margin:1.5em;color:#222}
h1{font-size:1.3em;margin:0 0 .4em} h2{font-size:1.1em;margin:1.2em 0 .4em}
table{border-collapse:collapse;width:100%} th,td{padding:3px 8px;border-bottom:1px solid #ddd;text-align:left}
tr.job{cursor:pointer} tr.job:hover{background:#f4f7fb}
.bar{display:inline-block;width:120px;height:9px;background:#e4e8ee;vertical-align:middle;margin-right:6px}
.bar i{display:block;height:9px;background:#3a7bd5}
.state-succeeded{color:#18794e}.state-warning{color:#b25e09}.warning{color:#b25e09}.state-failed{color:#b42318}.state-cancelled{color:#777}.state-running{color:#3a7bd5}
#status{color:#666;font-size:.9em} #error{color:#b42318}
.charts{display:flex;flex-wrap:wrap;gap:12px} .chart{border:1px solid #ddd;padding:4px}
.chart text{font-size:10px;fill:#555}
</style></head><body>
<h1>sscreg &mdash; <span id="title">jobs</span></h1>
<div id="status"></div><div id="error"></div>
<div id="view"></div>
<script>
"use strict";
const params = new URLSearchParams(location.hash.slice(1));
const token = params.get("token") || "";
const jobId = params.get("job") || "";
const view = document.getElementById("view");
const esc = s => String(s == null ? "" : s).replace(/[&<>"]/g, c => ({"&":"&amp;","<":"&lt;",">":"&gt;","\"":"&quot;"}[c]));
const fmtS = s => s < 90 ? s.toFixed(0) + " s" : s < 5400 ? (s / 60).toFixed(1) + " min" : (s / 3600).toFixed(1) + " h";
async function api(path) {
  const r = await fetch(path, {headers: token ? {"Authorization": "Bearer " + token} : {}});
  const body = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(r.status + ": " + (body.error || r.statusText));
  return body;
}
function bar(p) { return '<span class="bar"><i style="width:' + Math.max(0, Math.min(100, p)).toFixed(1) + '%"></i></span>'; }
function link(id) { return "#job=" + encodeURIComponent(id) + (token ? "&token=" + encodeURIComponent(token) : ""); }
function stamp(ok, msg) {
  document.getElementById("status").textContent = "updated " + new Date().toLocaleTimeString();
  document.getElementById("error").textContent = ok ? "" : msg;
}
// A succeeded job none of whose fragments registered: its cloud is the drive as delivered.
function nothingRegistered(j) { return j.state === "succeeded" && j.fragments_total > 0 && j.fragments_failed === j.fragments_total; }
async function listView() {
  try {
    const d = await api("/api/jobs?limit=200");
    let h = '<table id="jobs"><tr><th>name</th><th>id</th><th>tenant</th><th>state</th><th>stage</th><th>progress</th>' +
            '<th>fragments</th><th>age</th><th>duration</th></tr>';
    for (const j of d.jobs) {
      h += '<tr class="job" data-job-id="' + esc(j.id) + '" onclick="location.hash=\'' + link(j.id) + '\'">' +
           '<td>' + esc(j.name) + '</td><td><a href="' + link(j.id) + '">' + esc(j.id) + '</a></td><td>' + esc(j.tenant) +
           '</td><td class="state state-' + (j.warning ? 'warning' : esc(j.state)) + '" title="' + esc(j.warning || "") + '">' +
           esc(j.state) + (nothingRegistered(j) ? ', none registered' : (j.warning ? ' (!)' : '')) + '</td><td>' + esc(j.stage) +
           '</td><td>' + bar(j.percent) + '<span class="pct">' + j.percent.toFixed(1) + '%</span></td><td>' + j.fragments_done +
           '/' + j.fragments_total + (j.fragments_failed ? ' (' + j.fragments_failed + ' failed)' : '') + '</td><td>' +
           fmtS(j.age_s) + '</td><td>' + (j.duration_s > 0 ? fmtS(j.duration_s) : "") + '</td></tr>';
    }
    view.innerHTML = h + '</table>' + (d.jobs.length ? '' : '<p id="no-jobs">No jobs yet.</p>');
    stamp(true);
  } catch (e) { stamp(false, e.message); }
}
function chart(rows, key, label, scale) {
  const pts = rows.map(r => [r.gps_time_mid, r[key] * scale]);
  const W = 260, H = 120, P = 28;
  const xs = pts.map(p => p[0]), ys = pts.map(p => p[1]);
  const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(0, ...ys), y1 = Math.max(0, ...ys);
  const sx = x => P + (x1 > x0 ? (x - x0) / (x1 - x0) : 0.5) * (W - P - 6);
  const sy = y => H - 16 - (y1 > y0 ? (y - y0) / (y1 - y0) : 0.5) * (H - 28);
  const line = pts.map(p => sx(p[0]).toFixed(1) + "," + sy(p[1]).toFixed(1)).join(" ");
  let s = '<svg class="drift" data-series="' + key + '" width="' + W + '" height="' + H + '">';
  s += '<line x1="' + P + '" x2="' + (W - 6) + '" y1="' + sy(0) + '" y2="' + sy(0) + '" stroke="#bbb"/>';
  s += '<polyline fill="none" stroke="#3a7bd5" stroke-width="1.5" points="' + line + '"/>';
  for (let i = 0; i < pts.length; ++i)
    s += '<circle r="2.5" cx="' + sx(pts[i][0]).toFixed(1) + '" cy="' + sy(pts[i][1]).toFixed(1) + '" fill="' +
         (rows[i].failed ? '#b42318' : '#3a7bd5') + '"/>';
  s += '<text x="4" y="11">' + label + '</text><text x="4" y="' + (H - 3) + '">' + y0.toFixed(1) + '..' + y1.toFixed(1) +
       '</text></svg>';
  return '<div class="chart">' + s + '</div>';
}
let report = null;
async function jobView() {
  try {
    const j = await api("/api/jobs/" + encodeURIComponent(jobId));
    document.getElementById("title").textContent = j.name + " (" + j.id + ")";
    let h = '<p><a href="#' + (token ? "token=" + encodeURIComponent(token) : "") + '" onclick="setTimeout(() => location.reload())">all jobs</a></p>' +
            '<p id="job-state" class="state-' + esc(j.state) + '">' + esc(j.state) + ' &mdash; ' + esc(j.stage) + ' ' + bar(j.percent) +
            '<span class="pct">' + j.percent.toFixed(1) + '%</span> fragments ' + j.fragments_done + '/' + j.fragments_total +
            (j.error ? ' &mdash; ' + esc(j.error) : '') + '</p>';
    if (j.warning) h += '<ul id="job-warning" class="warning">' + j.warning.split("\n").map(w => '<li>' + esc(w) + '</li>').join("") + '</ul>';
    if (j.state === "succeeded" && !report) report = await api("/api/jobs/" + encodeURIComponent(jobId) + "/report");
    if (report) {
      const s = report.summary, q = s.quality || {};
      h += '<h2>Summary</h2><p id="summary">' + s.fragments + ' fragments, ' + s.ok + ' registered, ' + s.failed + ' failed; ' +
           'quality: ' + (q.fragments_bad || 0) + ' bad, mean |M3C2| ' + ((q.mean_abs_m3c2_m || 0) * 1000).toFixed(1) + ' mm</p>';
      h += '<h2>Fragments</h2><table id="fragments"><tr><th>#</th><th>status</th><th>GPS time</th><th>points</th>' +
           '<th>quality</th><th>mean |M3C2|</th><th>patches</th><th>notes</th></tr>';
      for (const f of report.fragments) {
        const fq = f.quality || {};
        h += '<tr><td>' + f.index + '</td><td class="state-' + (f.status === "ok" ? "succeeded" : "failed") + '">' + esc(f.status) +
             '</td><td>' + f.gps_time[0].toFixed(1) + '&ndash;' + f.gps_time[1].toFixed(1) + '</td><td>' + f.points + '</td><td>' +
             esc(fq.verdict) + '</td><td>' + (fq.mean_abs_m != null ? (fq.mean_abs_m * 1000).toFixed(1) + ' mm' : '') + '</td><td>' +
             (fq.patches != null ? fq.patches : '') + '</td><td>' + esc([f.reason, fq.verdict === "bad" ? "quality: " + fq.why : "", ...(fq.warnings || [])].filter(x => x).join("; ")) + '</td></tr>';
      }
      h += '</table><h2>Drift (correction relative to the first fragment, along GPS time)</h2><div class="charts" id="drift">';
      const rows = (report.drift && report.drift.ssc && report.drift.ssc.rows) || [];
      for (const [k, l, sc] of [["rel_tx_m", "tx (mm)", 1000], ["rel_ty_m", "ty (mm)", 1000], ["rel_tz_m", "tz (mm)", 1000],
                                ["rel_rx_deg", "rx (deg)", 1], ["rel_ry_deg", "ry (deg)", 1], ["rel_rz_deg", "rz (deg)", 1]])
        h += chart(rows, k, l, sc);
      h += '</div>';
    }
    view.innerHTML = h;
    stamp(true);
    return j.state;
  } catch (e) { stamp(false, e.message); return "error"; }
}
async function loop() {
  if (!token) {
    view.innerHTML = '<p id="need-token">This dashboard shows jobs to holders of a token: open it as <code>/#token=TOKEN</code> ' +
                     '(a viewer token sees every tenant). Without a tokens file on the daemon any token works.</p>';
  }
  if (jobId) {
    const st = await jobView();
    if (st === "queued" || st === "running" || st === "error") setTimeout(loop, 1000);
  } else {
    await listView();
    setTimeout(loop, 1000);
  }
}
window.addEventListener("hashchange", () => location.reload());
loop();
</script></body></html>
)HTML";

}  // namespace sscreg::server
