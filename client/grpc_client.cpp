#include "client/grpc_client.hpp"

#include "grpc/health/v1/health.grpc.pb.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <grpcpp/grpcpp.h>
#include <openssl/evp.h>

namespace sscreg::client {

namespace {
Status from_grpc(const grpc::Status& s) {
  if (s.ok()) return {};
  return Status(static_cast<Code>(static_cast<int>(s.error_code())), s.error_message());
}

// Finishes (and frees) a digest: lower-case hex.
std::string hex_digest(EVP_MD_CTX* ctx) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, md, &len);
  EVP_MD_CTX_free(ctx);
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) hex += fmt::format("{:02x}", md[i]);
  return hex;
}

// The optional trajectory CSV, into the spec.
Status read_trajectory(const SubmitArgs& a, v1::JobSpec& spec) {
  if (a.trajectory.empty()) return {};
  std::ifstream t(a.trajectory, std::ios::binary);
  if (!t) return not_found("{}: cannot read the trajectory", a.trajectory);
  std::stringstream ss;
  ss << t.rdbuf();
  spec.set_trajectory_csv(ss.str());
  return {};
}

}  // namespace

Result<std::string> sha256_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return not_found("{}: cannot read", path);
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    EVP_DigestUpdate(ctx, buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  return hex_digest(ctx);
}

Result<std::unique_ptr<RemoteClient>> RemoteClient::connect(const Connection& c) {
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!c.tls_ca.empty()) {
    std::ifstream in(c.tls_ca);
    if (!in) return not_found("{}: cannot read the CA certificate", c.tls_ca);
    std::stringstream ss;
    ss << in.rdbuf();
    grpc::SslCredentialsOptions o;
    o.pem_root_certs = ss.str();
    creds = grpc::SslCredentials(o);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(8 << 20);
  // 1 MiB upload chunks travel in a few large HTTP/2 frames rather than 64 of 16 KiB.
  args.SetInt(GRPC_ARG_HTTP2_MAX_FRAME_SIZE, (1 << 24) - 1);
  args.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 8 << 20);
  auto client = std::make_unique<RemoteClient>();
  client->conn_ = c;
  client->channel_ = grpc::CreateCustomChannel(c.address, creds, args);
  client->stub_ = v1::Registration::NewStub(client->channel_);
  return client;
}

void RemoteClient::prepare(grpc::ClientContext& ctx, bool unary) const {
  if (!conn_.token.empty()) ctx.AddMetadata("authorization", "Bearer " + conn_.token);
  if (unary && conn_.deadline_s > 0)
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<long>(conn_.deadline_s * 1000)));
}

Result<v1::Job> RemoteClient::submit(const SubmitArgs& a) {
  std::vector<std::string> paths = {a.file};
  paths.insert(paths.end(), a.more_files.begin(), a.more_files.end());
  v1::SubmitRequest first;
  auto* spec = first.mutable_spec();
  spec->set_name(a.name.empty() ? std::filesystem::path(a.file).filename().string() : a.name);
  *spec->mutable_options() = a.options;
  std::uint64_t size = 0;
  for (const auto& p : paths) {
    SSCREG_ASSIGN_OR_RETURN(std::string sha, sha256_file(p));
    std::error_code ec;
    const std::uint64_t n = std::filesystem::file_size(p, ec);
    if (ec) return not_found("{}: {}", p, ec.message());
    size += n;
    if (paths.size() == 1) {
      spec->set_expected_size(n);
      spec->set_sha256(sha);
    } else {
      auto* f = spec->add_files();
      f->set_name(std::filesystem::path(p).filename().string());
      f->set_size(n);
      f->set_sha256(sha);
    }
  }
  SSCREG_TRY(read_trajectory(a, *spec));
  return upload(first, [&](grpc::ClientWriter<v1::SubmitRequest>& writer) {
    std::uint64_t sent = 0;
    v1::SubmitRequest chunk;
    bool ok = true;
    for (const auto& p : paths) {  // the files' bytes one after another
      std::ifstream in(p, std::ios::binary);
      while (ok && in) {
        std::string* buf = chunk.mutable_chunk();
        buf->resize(1 << 20);
        in.read(buf->data(), static_cast<std::streamsize>(buf->size()));
        buf->resize(static_cast<std::size_t>(in.gcount()));
        if (buf->empty()) break;
        ok = writer.Write(chunk);
        sent += buf->size();
        if (a.progress) a.progress(sent, size);
      }
    }
  });
}

Result<v1::Job> RemoteClient::upload(const v1::SubmitRequest& first,
                                     const std::function<void(grpc::ClientWriter<v1::SubmitRequest>&)>& send) {
  grpc::ClientContext ctx;
  prepare(ctx, false);
  v1::Job job;
  auto writer = stub_->Submit(&ctx, &job);
  if (writer->Write(first)) send(*writer);
  writer->WritesDone();
  SSCREG_TRY(from_grpc(writer->Finish()));
  return job;
}

std::vector<v1::PointBatch> point_batches(const cloud::Cloud& c, std::size_t per_batch) {
  std::vector<v1::PointBatch> out;
  per_batch = std::max<std::size_t>(per_batch, 1);
  for (std::size_t from = 0; from < c.size(); from += per_batch) {
    const std::size_t n = std::min(per_batch, c.size() - from);
    v1::PointBatch& b = out.emplace_back();
    b.set_origin_x(c.origin.x());
    b.set_origin_y(c.origin.y());
    b.set_origin_z(c.origin.z());
    b.mutable_xyz()->resize(12 * n);
    b.mutable_gps_time()->resize(8 * n);
    // Packed as the daemon reads them: n x 3 float32, then n float64 (std::vector keeps both dense).
    std::memcpy(b.mutable_xyz()->data(), c.xyz[from].data(), 12 * n);
    std::memcpy(b.mutable_gps_time()->data(), &c.gps_time[from], 8 * n);
  }
  return out;
}

Result<v1::Job> RemoteClient::submit_points(const SubmitArgs& a, const std::vector<v1::PointBatch>& batches, bool checksum_last) {
  v1::SubmitRequest first;
  auto* spec = first.mutable_spec();
  spec->set_name(a.name);
  *spec->mutable_options() = a.options;
  EVP_MD_CTX* md = EVP_MD_CTX_new();
  EVP_DigestInit_ex(md, EVP_sha256(), nullptr);
  for (const auto& b : batches) {
    EVP_DigestUpdate(md, b.xyz().data(), b.xyz().size());
    EVP_DigestUpdate(md, b.gps_time().data(), b.gps_time().size());
  }
  const std::string digest = hex_digest(md);
  if (!checksum_last) spec->set_sha256(digest);
  SSCREG_TRY(read_trajectory(a, *spec));
  return upload(first, [&](grpc::ClientWriter<v1::SubmitRequest>& writer) {
    v1::SubmitRequest msg;
    for (std::size_t k = 0; k < batches.size(); ++k) {
      *msg.mutable_points() = batches[k];
      if (!writer.Write(msg)) return;
    }
    if (checksum_last) {
      msg.set_points_sha256(digest);
      writer.Write(msg);
    }
  });
}

Result<v1::Job> RemoteClient::get(const std::string& id) {
  grpc::ClientContext ctx;
  prepare(ctx, true);
  v1::GetJobRequest r;
  r.set_id(id);
  v1::Job j;
  SSCREG_TRY(from_grpc(stub_->GetJob(&ctx, r, &j)));
  return j;
}

Result<v1::ListJobsResponse> RemoteClient::list(v1::JobState state, std::uint32_t page_size, const std::string& page_token) {
  grpc::ClientContext ctx;
  prepare(ctx, true);
  v1::ListJobsRequest r;
  r.set_state(state);
  r.set_page_size(page_size);
  r.set_page_token(page_token);
  v1::ListJobsResponse out;
  SSCREG_TRY(from_grpc(stub_->ListJobs(&ctx, r, &out)));
  return out;
}

Result<v1::Job> RemoteClient::watch(const std::string& id, const std::function<void(const v1::Job&)>& on_event) {
  grpc::ClientContext ctx;
  prepare(ctx, false);
  v1::WatchJobRequest r;
  r.set_id(id);
  auto reader = stub_->WatchJob(&ctx, r);
  v1::JobEvent e;
  v1::Job last;
  while (reader->Read(&e)) {
    last = e.job();
    if (on_event) on_event(last);
  }
  SSCREG_TRY(from_grpc(reader->Finish()));
  return last;
}

Result<v1::Report> RemoteClient::report(const std::string& id) {
  grpc::ClientContext ctx;
  prepare(ctx, true);
  v1::GetReportRequest r;
  r.set_id(id);
  v1::Report out;
  SSCREG_TRY(from_grpc(stub_->GetReport(&ctx, r, &out)));
  return out;
}

Status RemoteClient::download(const std::string& id, const std::string& artifact, const std::string& out_path) {
  grpc::ClientContext ctx;
  prepare(ctx, false);
  v1::DownloadRequest r;
  r.set_id(id);
  r.set_artifact(artifact);
  auto reader = stub_->Download(&ctx, r);
  const std::string tmp = out_path + ".part";
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) return make_status(Code::kPermissionDenied, "{}: cannot write", tmp);
  v1::DownloadChunk c;
  std::uint64_t total = 0, got = 0;
  bool first = true;
  while (reader->Read(&c)) {
    if (first) total = c.total_size();
    first = false;
    out.write(c.data().data(), static_cast<std::streamsize>(c.data().size()));
    got += c.data().size();
  }
  out.close();
  const Status s = from_grpc(reader->Finish());
  if (!s.ok() || got != total || !out) {
    std::remove(tmp.c_str());
    if (!s.ok()) return s;
    return make_status(Code::kDataLoss, "{}: received {} of {} bytes", artifact, got, total);
  }
  if (std::rename(tmp.c_str(), out_path.c_str()) != 0) return make_status(Code::kInternal, "{}: cannot rename into place", out_path);
  return {};
}

Result<v1::Job> RemoteClient::cancel(const std::string& id) {
  grpc::ClientContext ctx;
  prepare(ctx, true);
  v1::CancelJobRequest r;
  r.set_id(id);
  v1::Job j;
  SSCREG_TRY(from_grpc(stub_->CancelJob(&ctx, r, &j)));
  return j;
}

Result<v1::ReferenceInfo> RemoteClient::reference() {
  grpc::ClientContext ctx;
  prepare(ctx, true);
  v1::GetReferenceRequest r;
  v1::ReferenceInfo out;
  SSCREG_TRY(from_grpc(stub_->GetReference(&ctx, r, &out)));
  return out;
}

Result<std::string> RemoteClient::health() {
  grpc::ClientContext ctx;
  prepare(ctx, true);
  auto stub = grpc::health::v1::Health::NewStub(channel_);
  grpc::health::v1::HealthCheckRequest req;
  grpc::health::v1::HealthCheckResponse resp;
  SSCREG_TRY(from_grpc(stub->Check(&ctx, req, &resp)));
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(resp.status());
}

Result<v1::ReferenceInfo> RemoteClient::load_reference(const std::vector<std::string>& files) {
  grpc::ClientContext ctx;
  prepare(ctx, false);  // building a large reference outlasts the unary deadline
  v1::LoadReferenceRequest r;
  for (const auto& f : files) r.add_files(f);
  v1::ReferenceInfo out;
  SSCREG_TRY(from_grpc(stub_->LoadReference(&ctx, r, &out)));
  return out;
}

}  // namespace sscreg::client
