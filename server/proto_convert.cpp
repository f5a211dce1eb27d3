#include "server/proto_convert.hpp"

#include "core/base/utf8.hpp"

namespace sscreg::server {

void to_proto(const JobRecord& j, v1::Job& out) {
  out.Clear();
  out.set_id(j.id);
  out.set_tenant(j.tenant);
  out.set_name(j.name);
  out.set_state(static_cast<v1::JobState>(static_cast<int>(j.state)));
  const auto o = nlohmann::json::parse(j.options_json, nullptr, false);
  if (o.is_object()) {
    out.mutable_options()->set_fragmentation(o.value("fragmentation", ""));
    out.mutable_options()->set_coarse(o.value("coarse", ""));
    out.mutable_options()->set_plain_gicp(o.value("plain_gicp", false));
    out.mutable_options()->set_compress_output(o.value("compress_output", false));
    out.mutable_options()->set_motion(o.value("motion", ""));
    out.mutable_options()->set_stops(o.value("stops", ""));
    out.mutable_options()->set_settings(o.value("settings", ""));
  }
  out.mutable_options()->set_priority(j.priority);
  out.set_stage(j.stage);
  out.set_fragments_done(j.fragments_done);
  out.set_fragments_total(j.fragments_total);
  out.set_percent(j.percent);
  out.set_created_at(j.created_at);
  out.set_started_at(j.started_at);
  out.set_finished_at(j.finished_at);
  out.set_error(valid_utf8(j.error));
  out.set_upload_bytes(j.upload_bytes);
  out.set_attempts(j.attempts);
  out.set_warning(valid_utf8(j.warning));
  out.set_fragments_failed(j.fragments_failed);
  for (const auto& f : client_file_names(j)) out.add_files(f);
  const auto st = nlohmann::json::parse(j.stage_seconds_json, nullptr, false);
  if (st.is_object())
    for (const auto& [k, v] : st.items())
      if (v.is_number()) (*out.mutable_stage_seconds())[k] = v.get<double>();
}

std::string options_json(const v1::JobOptions& o) {
  return nlohmann::json{{"fragmentation", o.fragmentation()},
                        {"coarse", o.coarse()},
                        {"plain_gicp", o.plain_gicp()},
                        {"compress_output", o.compress_output()},
                        {"motion", o.motion()},
                        {"stops", o.stops()},
                        {"settings", o.settings()}}
      .dump();
}

void to_proto(const std::string& job_id, const nlohmann::json& r, const std::string& text, v1::Report& out) {
  out.set_job_id(job_id);
  out.set_json(text);
  const auto& s = r.at("summary");
  out.set_fragments(s.value("fragments", 0u));
  out.set_fragments_ok(s.value("ok", 0u));
  out.set_fragments_failed(s.value("failed", 0u));
  out.set_source_points(s.value("source_points", std::uint64_t{0}));
  for (const auto& f : r.at("fragments")) {
    auto* fs = out.add_fragment();
    fs->set_index(f.value("index", 0u));
    fs->set_gps_time_begin(f["gps_time"][0].get<double>());
    fs->set_gps_time_end(f["gps_time"][1].get<double>());
    fs->set_status(f.value("status", ""));
    fs->set_reason(f.value("reason", ""));
    for (const auto& v : f["transform"]) fs->add_transform(v.get<double>());
  }
}

}  // namespace sscreg::server
