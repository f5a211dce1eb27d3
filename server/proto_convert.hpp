#pragma once
/// \file Core and server structs <-> sscreg.v1 messages (the only file that includes both).

#include <nlohmann/json.hpp>

#include "server/jobs/job_store.hpp"
#include "sscreg/v1/registration.pb.h"

namespace sscreg::server {

void to_proto(const JobRecord& j, v1::Job& out);
/// JobOptions -> the JSON kept in the store.
std::string options_json(const v1::JobOptions& o);
/// A report.json -> the Report message.
void to_proto(const std::string& job_id, const nlohmann::json& report, const std::string& text, v1::Report& out);

}  // namespace sscreg::server
