// Submit: a JobSpec, then file chunks or point batches streamed to the blob store, verified
// (size, SHA-256, readable format with GPS time) before the job is queued.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>
#include <random>
#include <unordered_map>

#include <spdlog/spdlog.h>

#include "core/io/crs.hpp"
#include "core/io/las_header.hpp"
#include "core/io/point_io.hpp"
#include "core/io/trajectory.hpp"
#include "core/pipeline/config.hpp"
#include "core/pipeline/input_checks.hpp"
#include "core/pipeline/register.hpp"
#include "server/log/logging.hpp"
#include "server/proto_convert.hpp"
#include "server/registration_service.hpp"
#include "server/status_mapping.hpp"

namespace sscreg::server {

namespace {

constexpr std::size_t kMaxChunk = 1u << 20;
constexpr int kMaxFiles = 1000;
constexpr std::size_t kFirstTimes = 1u << 16;  // points of each file whose GPS times are looked at on upload

// Whether `inner` lies within `outer` grown by `margin_m` (an empty `inner` does).
bool contains(const cloud::Box& outer, const cloud::Box& inner, double margin_m) {
  if (inner.empty()) return true;
  return (inner.min.array() >= outer.min.array() - margin_m).all() && (inner.max.array() <= outer.max.array() + margin_m).all();
}

bool sha256_hex(const std::string& s) { return s.size() == 64 && s.find_first_not_of("0123456789abcdef") == std::string::npos; }

// JobSpec.files[i].name: a plain file name we can store under it and name its output by.
Status check_file_name(const std::string& name, int i) {
  const std::string field = fmt::format("JobSpec.files[{}].name", i);
  if (name.empty()) return invalid_argument("{}: empty (the file's name, e.g. tile_1.las)", field);
  if (name.size() > 200) return invalid_argument("{}: {} characters, at most 200", field, name.size());
  if (name.front() == '.') return invalid_argument("{}: '{}' starts with '.'", field, name);
  for (const char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' || c == '+'))
      return invalid_argument("{}: '{}' holds '{}': a file name without a directory takes letters, digits and '.', '_', '-', '+'",
                              field, name, c);
  return {};
}

std::string new_job_id() {
  static std::mutex mu;
  static std::mt19937_64 rng(std::random_device{}());
  std::lock_guard lock(mu);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  return fmt::format("{:011x}{:05x}", static_cast<std::uint64_t>(ms), rng() & 0xFFFFF);
}

const char* extension(v1::FileFormat f) {
  switch (f) {
    case v1::FILE_FORMAT_LAS: return "las";
    case v1::FILE_FORMAT_PLY: return "ply";
    case v1::FILE_FORMAT_PCD: return "pcd";
    case v1::FILE_FORMAT_TEXT: return "txt";
    case v1::FILE_FORMAT_LAZ: return "laz";
    default: return "bin";
  }
}

class UploadReactor final : public grpc::ServerReadReactor<v1::SubmitRequest> {
 public:
  UploadReactor(ServiceCore& core, grpc::CallbackServerContext* ctx, Caller caller, v1::Job* response)
      : core_(core), ctx_(ctx), caller_(std::move(caller)), response_(response) {
    if (Status s = core_.acquire_upload(caller_.tenant); !s.ok()) {
      Finish(to_grpc(s));
      return;
    }
    holding_slot_ = true;
    auto active = core_.store.count_active(caller_.tenant);
    if (!active.ok()) {
      Finish(to_grpc(active.status()));
      return;
    }
    if (*active >= core_.limits.max_active_jobs) {
      Finish(to_grpc(make_status(Code::kResourceExhausted, "tenant '{}' has {} queued or running jobs (limit {})", caller_.tenant,
                                 *active, core_.limits.max_active_jobs)));
      return;
    }
    id_ = new_job_id();
    t_start_ = std::chrono::steady_clock::now();
    StartRead(&req_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      complete();
      return;
    }
    if (Status s = consume(); !s.ok()) {
      fail(s);
      return;
    }
    ++messages_;
    StartRead(&req_);
  }

  void OnDone() override {
    if (holding_slot_) core_.release_upload(caller_.tenant);
    if (!id_.empty()) core_.metrics.upload(accepted_, accepted_ ? bytes_ : 0);
    file_.reset();  // an uncommitted upload leaves nothing
    points_.reset();
    if (!accepted_ && !id_.empty()) core_.blobs.remove(id_);
    delete this;
  }

 private:
  Status consume() {
    if (messages_ == 0) {
      if (!req_.has_spec()) return invalid_argument("message 0: the first message of Submit must be a JobSpec");
      return take_spec(req_.spec());
    }
    if (req_.has_spec()) return invalid_argument("message {}: a second JobSpec (only the first message carries one)", messages_);
    if (req_.has_chunk()) return take_chunk(req_.chunk());
    if (req_.has_points()) return take_points(req_.points());
    if (req_.payload_case() == v1::SubmitRequest::kPointsSha256) return take_points_sha256(req_.points_sha256());
    return invalid_argument("message {}: empty SubmitRequest (expected chunk or points)", messages_);
  }

  Status take_spec(const v1::JobSpec& s) {
    spec_ = s;
    pipeline::RegisterOptions probe = core_.scheduler.defaults();
    if (Status st = pipeline::apply_job_flags({s.options().fragmentation(), s.options().coarse(), s.options().plain_gicp(),
                                                   s.options().motion(), s.options().stops()},
                                                  probe); !st.ok())
      return invalid_argument("JobSpec.options: {}", st.message());
    if (s.options().settings().size() > (64u << 10))
      return invalid_argument("JobSpec.options.settings: {} bytes, at most 65536", s.options().settings().size());
    if (!s.options().settings().empty()) {
      pipeline::RegisterConfig cfg;
      SSCREG_TRY(pipeline::parse_register_config(s.options().settings(), "JobSpec.options.settings", probe, cfg));
      SSCREG_TRY(pipeline::check_reference_settings(core_.scheduler.defaults(), probe, "JobSpec.options.settings"));
    }
    check_crs_units_ = probe.check_crs_units;
    if (s.files_size() > 0) {
      SSCREG_TRY(take_files(s));
    } else {
      if (!v1::FileFormat_IsValid(s.format())) return invalid_argument("JobSpec.format: unknown value {}", static_cast<int>(s.format()));
      // A point stream (no expected_size) may send its checksum after its last batch instead.
      if (!(s.sha256().empty() && s.expected_size() == 0) && !sha256_hex(s.sha256()))
        return invalid_argument("JobSpec.sha256: expected 64 lower-case hex digits, got '{}'", s.sha256());
      if (s.expected_size() > core_.limits.max_upload_bytes)
        return make_status(Code::kResourceExhausted, "JobSpec.expected_size {} bytes exceeds the upload limit of {} bytes",
                           s.expected_size(), core_.limits.max_upload_bytes);
    }
    if (!s.trajectory_csv().empty()) {
      SSCREG_TRY(core_.blobs.put(id_, "trajectory.csv", s.trajectory_csv()));
      // Read now, so that a trajectory the job could not read is refused before the drive's bytes.
      const std::string path = core_.blobs.job_dir(id_) + "/trajectory.csv";
      auto traj = io::read_trajectory(path);
      if (!traj.ok()) return invalid_argument("{}", name_for_client(traj.status().message(), path, "JobSpec.trajectory_csv"));
      trajectory_ = std::move(*traj);
    }
    return {};
  }

  // A drive of several files: each one's name, format, size and checksum.
  Status take_files(const v1::JobSpec& s) {
    if (s.files_size() > kMaxFiles) return invalid_argument("JobSpec.files: {} files, at most {}", s.files_size(), kMaxFiles);
    if (s.format() != v1::FILE_FORMAT_UNSPECIFIED || s.expected_size() != 0 || !s.sha256().empty())
      return invalid_argument("JobSpec: with files, format, expected_size and sha256 stay unset (each of JobSpec.files carries its own)");
    std::uint64_t total = 0;
    std::unordered_map<std::string, int> by_stem;  // each corrected output's stem, by the file that names it
    for (int i = 0; i < s.files_size(); ++i) {
      const v1::SourceFile& f = s.files(i);
      SSCREG_TRY(check_file_name(f.name(), i));
      if (!v1::FileFormat_IsValid(f.format()))
        return invalid_argument("JobSpec.files[{}].format: unknown value {}", i, static_cast<int>(f.format()));
      if (!sha256_hex(f.sha256()))
        return invalid_argument("JobSpec.files[{}].sha256: expected 64 lower-case hex digits, got '{}'", i, f.sha256());
      if (f.size() == 0) return invalid_argument("JobSpec.files[{}].size: 0 bytes ('{}'): a drive file holds points", i, f.name());
      total += f.size();
      const std::string stem = std::filesystem::path(f.name()).stem().string();
      if (const auto [it, fresh] = by_stem.emplace(stem, i); !fresh)
        return invalid_argument("JobSpec.files[{}] '{}' and [{}] '{}': one stem '{}' would name both corrected files "
                                "(registered-{}.las): rename one",
                                it->second, s.files(it->second).name(), i, f.name(), stem, stem);
    }
    if (total > core_.limits.max_upload_bytes)
      return make_status(Code::kResourceExhausted, "JobSpec.files: {} bytes in {} files exceed the upload limit of {} bytes", total,
                         s.files_size(), core_.limits.max_upload_bytes);
    return {};
  }

  // The next bytes of a drive of several files: they fill the files in order, each closed
  // (checksum verified, stored) when its size is reached.
  Status take_file_bytes(const std::string& data) {
    std::size_t off = 0;
    while (off < data.size()) {
      const int i = static_cast<int>(stored_.size());
      if (i >= spec_.files_size())
        return invalid_argument("message {}: {} bytes after the end of the last of JobSpec.files ('{}')", messages_, data.size() - off,
                                spec_.files(spec_.files_size() - 1).name());
      const v1::SourceFile& f = spec_.files(i);
      if (!file_) {
        SSCREG_ASSIGN_OR_RETURN(file_, core_.blobs.begin_upload(id_, "sources/" + f.name()));
      }
      const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(data.size() - off, f.size() - file_->bytes()));
      SSCREG_TRY(file_->append(data.data() + off, take));
      off += take;
      if (file_->bytes() < f.size()) continue;
      const std::string got = file_->sha256();
      if (got != f.sha256())
        return invalid_argument("JobSpec.files[{}] '{}': checksum mismatch: the received bytes have SHA-256 {}, the spec says {}", i,
                                f.name(), got, f.sha256());
      SSCREG_TRY(file_->commit());
      stored_.push_back(file_->final_path());
      file_.reset();
    }
    return {};
  }

  Status take_chunk(const std::string& data) {
    if (points_) return invalid_argument("message {}: file bytes after point batches (one upload is one or the other)", messages_);
    if (data.size() > kMaxChunk) return invalid_argument("message {}: chunk of {} bytes exceeds 1 MiB", messages_, data.size());
    if (spec_.files_size() > 0) return take_file_bytes(data);
    if (!file_) {
      SSCREG_ASSIGN_OR_RETURN(file_, core_.blobs.begin_upload(id_, std::string("source.") + extension(spec_.format())));
    }
    if (file_->bytes() + data.size() > spec_.expected_size())
      return invalid_argument("message {}: {} bytes received, more than JobSpec.expected_size {}", messages_,
                              file_->bytes() + data.size(), spec_.expected_size());
    return file_->append(data.data(), data.size());
  }

  // A point stream's checksum after its last batch (JobSpec.sha256 left empty).
  Status take_points_sha256(const std::string& hex) {
    if (file_ || !stored_.empty() || spec_.files_size() > 0 || spec_.expected_size() > 0)
      return invalid_argument("message {}: points_sha256 in a file upload (its checksum is JobSpec.sha256)", messages_);
    if (!spec_.sha256().empty())
      return invalid_argument("message {}: points_sha256, but JobSpec.sha256 already gave the stream's checksum", messages_);
    if (!points_sha256_.empty()) return invalid_argument("message {}: a second points_sha256 (it ends the stream, once)", messages_);
    if (!sha256_hex(hex)) return invalid_argument("message {}: points_sha256: expected 64 lower-case hex digits, got '{}'", messages_, hex);
    points_sha256_ = hex;
    return {};
  }

  Status take_points(const v1::PointBatch& b) {
    if (file_ || !stored_.empty()) return invalid_argument("message {}: point batch after file bytes (one upload is one or the other)", messages_);
    if (!points_sha256_.empty()) return invalid_argument("message {}: a point batch after points_sha256 (it ends the stream)", messages_);
    if (spec_.files_size() > 0)
      return invalid_argument("message {}: a point batch, but JobSpec.files declares files (their bytes come as chunks)", messages_);
    if (b.xyz().size() % 12 != 0)
      return invalid_argument("message {}: PointBatch.xyz holds {} bytes, not a multiple of 12 (3 x float32)", messages_, b.xyz().size());
    const std::size_t n = b.xyz().size() / 12;
    if (b.gps_time().size() != 8 * n)
      return invalid_argument("message {}: PointBatch.gps_time holds {} bytes, expected {} (8 per point)", messages_,
                              b.gps_time().size(), 8 * n);
    const Eigen::Vector3d origin(b.origin_x(), b.origin_y(), b.origin_z());
    if (!origin.allFinite())
      return invalid_argument("message {}: PointBatch origin ({}, {}, {}) is not finite: expected the absolute coordinates (m) the "
                              "batch's float offsets are relative to",
                              messages_, origin.x(), origin.y(), origin.z());
    point_count_ += n;
    if (point_count_ > core_.limits.max_points)
      return make_status(Code::kResourceExhausted, "upload exceeds the limit of {} points", core_.limits.max_points);
    cloud::Cloud c;
    c.origin = origin;
    c.resize(n, cloud::kGpsTime);
    std::memcpy(static_cast<void*>(c.xyz.data()), b.xyz().data(), b.xyz().size());
    std::memcpy(c.gps_time.data(), b.gps_time().data(), b.gps_time().size());
    if (n == 0) return {};  // an empty batch (a feed's keep-alive) neither stores nor places anything
    if (!points_) {
      // Stored as LAS with GPS time, 1 mm, its offset the first batch's origin to the whole km:
      // the drive's batches may lie up to 2,000 km from it.
      batches_offset_ = (origin / 1000.0).array().round() * 1000.0;
      points_path_ = core_.blobs.job_dir(id_) + "/source.las";
      std::error_code ec;
      std::filesystem::create_directories(core_.blobs.job_dir(id_), ec);
      io::WriteOptions o;
      o.las = io::las::choose_layout(cloud::kGpsTime, batches_offset_);
      SSCREG_ASSIGN_OR_RETURN(points_, io::open_writer(points_path_, o));
    }
    constexpr double kReach = 2.0e6;  // m: within the 32-bit range of 1 mm around the offset
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = c.absolute(i);
      if (!p.allFinite() || !std::isfinite(c.gps_time[i]))
        return invalid_argument("message {}: PointBatch point {} is not finite: ({}, {}, {}) at GPS time {}", messages_, i,
                                c.xyz[i].x(), c.xyz[i].y(), c.xyz[i].z(), c.gps_time[i]);
      if (((p - batches_offset_).cwiseAbs().array() > kReach).any())
        return invalid_argument("message {}: PointBatch point {} at ({:.3f}, {:.3f}, {:.3f}) lies more than {:.0f} km from the first "
                                "batch's origin ({:.0f}, {:.0f}, {:.0f}): expected the points of one drive",
                                messages_, i, p.x(), p.y(), p.z(), kReach / 1000.0, batches_offset_.x(), batches_offset_.y(),
                                batches_offset_.z());
    }
    hash_.update(b.xyz().data(), b.xyz().size());
    hash_.update(b.gps_time().data(), b.gps_time().size());
    return points_->write(c);
  }

  // Rejects the upload: its blobs go before the client hears why (so a client that looks
  // finds nothing left), then the status.
  void fail(const Status& s) {
    file_.reset();
    points_.reset();
    if (!id_.empty()) core_.blobs.remove(id_);
    Finish(to_grpc(s));
  }

  // The call ended: the client closed its side (an upload to accept), or the deadline
  // passed or the client cancelled (nothing is kept).
  void complete() {
    if (ctx_->IsCancelled()) {
      fail(make_status(Code::kDeadlineExceeded, "the call ended (deadline or cancellation) before the upload completed: "
                                                "nothing was kept"));
      return;
    }
    if (Status s = finish_upload(); !s.ok()) {
      fail(s);
      return;
    }
    accepted_ = true;
    Finish(grpc::Status::OK);
  }

  Status finish_upload() {
    if (messages_ == 0) return invalid_argument("the upload carried no JobSpec");
    std::string source;
    std::vector<std::string> more;
    std::uint64_t bytes = 0;
    if (spec_.files_size() > 0) {
      const int i = static_cast<int>(stored_.size());
      if (i < spec_.files_size())
        return invalid_argument("upload incomplete: JobSpec.files[{}] '{}' received {} of its {} bytes{}", i, spec_.files(i).name(),
                                file_ ? file_->bytes() : 0, spec_.files(i).size(),
                                i + 1 < spec_.files_size() ? fmt::format(", and {} more file(s) none", spec_.files_size() - i - 1) : "");
      source = stored_.front();
      more.assign(stored_.begin() + 1, stored_.end());
      for (const auto& f : spec_.files()) bytes += f.size();
    } else if (file_) {
      bytes = file_->bytes();
      if (bytes != spec_.expected_size())
        return invalid_argument("upload incomplete: received {} bytes, JobSpec.expected_size is {}", bytes, spec_.expected_size());
      const std::string got = file_->sha256();
      if (got != spec_.sha256())
        return invalid_argument("checksum mismatch: the received bytes have SHA-256 {}, JobSpec.sha256 is {}", got, spec_.sha256());
      const auto t_commit = std::chrono::steady_clock::now();
      SSCREG_TRY(file_->commit());
      commit_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_commit).count();
      source = file_->final_path();
    } else if (points_) {
      const std::string got = hash_.hex();
      if (spec_.sha256().empty() && points_sha256_.empty())
        return invalid_argument("the point stream ended without its checksum: expected JobSpec.sha256 up front or points_sha256 after "
                                "the last batch");
      const bool up_front = !spec_.sha256().empty();
      const std::string& want = up_front ? spec_.sha256() : points_sha256_;
      if (got != want)
        return invalid_argument("checksum mismatch: the point payloads have SHA-256 {}, {} is {}", got,
                                up_front ? "JobSpec.sha256" : "points_sha256", want);
      SSCREG_TRY(points_->close());
      points_.reset();
      source = points_path_;
      bytes = std::filesystem::file_size(source);
    } else {
      return invalid_argument("the upload carried a JobSpec but no file bytes or points");
    }
    // The drive must be readable and registrable before it is accepted: each of its files.
    std::uint64_t declared = 0;
    std::vector<double> first_times;  // of every file, for the trajectory's check
    cloud::Box drive_box;              // the headers' bounds, where the first points confirm them
    bool box_known = true;
    for (std::size_t k = 0; k < 1 + more.size(); ++k) {
      const std::string& path = k == 0 ? source : more[k - 1];
      // Name the upload as the client knows it, not our blob path.
      const std::string as = spec_.files_size() > 0
                                 ? fmt::format("file '{}' of upload '{}'", spec_.files(static_cast<int>(k)).name(), spec_.name())
                                 : "upload '" + spec_.name() + "'";
      auto reader = io::open_reader(path);
      if (!reader.ok())
        return invalid_argument("the uploaded drive is not readable: {}", name_for_client(reader.status().message(), path, as));
      const auto& info = (*reader)->info();
      if (check_crs_units_)
        if (Status st = io::require_metres(as, info); !st.ok()) return st;
      if (!(info.attrs & cloud::kGpsTime))
        return invalid_argument("{} ({}) has no GPS time: registration needs it", spec_.files_size() > 0 ? as : "the uploaded drive",
                                io::format_name(info.format));
      // A first look at the times (all of them are read when the job runs): an export that
      // wrote none leaves every point at one time, refused here rather than queued.
      cloud::Cloud first;
      auto got = (*reader)->read(first, kFirstTimes);
      if (!got.ok())
        return invalid_argument("the uploaded drive is not readable: {}", name_for_client(got.status().message(), path, as));
      if (Status st = pipeline::check_first_times(spec_.files_size() > 0 ? as : "the drive of " + as, first.gps_time); !st.ok())
        return st;
      first_times.insert(first_times.end(), first.gps_time.begin(), first.gps_time.end());
      if (info.header_bounds && !info.header_bounds->empty() && contains(*info.header_bounds, first.bounds(), 1.0))
        drive_box.add(*info.header_bounds);
      else
        box_known = false;  // no header bounds (PLY, PCD, text), or ones the points contradict: the job checks
      declared += info.point_count.value_or(0);
      if (declared > core_.limits.max_points)
        return make_status(Code::kResourceExhausted, "the drive declares {} points{}, above the limit of {}", declared,
                           k > 0 ? fmt::format(" in its first {} files", k + 1) : "", core_.limits.max_points);
    }
    // A drive of another place than the daemon's reference would fail every fragment.
    if (const auto ref = core_.reference.get(); ref && box_known)
      SSCREG_TRY(pipeline::check_reference_overlap("upload '" + spec_.name() + "'", drive_box, ref->bounds()));
    if (trajectory_)
      SSCREG_TRY(pipeline::check_trajectory_times("the trajectory of upload '" + spec_.name() + "' (JobSpec.trajectory_csv)",
                                                  *trajectory_, first_times));
    JobRecord j;
    j.id = id_;
    j.tenant = caller_.tenant;
    j.name = spec_.name().empty() ? id_ : spec_.name();
    j.options_json = options_json(spec_.options());
    j.priority = spec_.options().priority();
    j.source_path = source;
    j.more_sources = std::move(more);
    if (!spec_.trajectory_csv().empty()) j.trajectory_path = core_.blobs.job_dir(id_) + "/trajectory.csv";
    j.created_at = unix_now();
    j.upload_bytes = bytes;
    bytes_ = bytes;
    // Checked again just before the job exists: a client whose deadline passed while the
    // drive was verified must not find a job it was told failed.
    if (ctx_->IsCancelled())
      return make_status(Code::kDeadlineExceeded, "the call's deadline passed while the upload was verified: nothing was kept");
    SSCREG_TRY(core_.store.create(j));
    const LogJobScope log_scope(id_);
    spdlog::info("job {} ({}, tenant {}): upload of {} bytes accepted in {:.3f} s (fsync + rename {:.3f} s)", id_, j.name,
                 caller_.tenant, bytes, std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start_).count(), commit_s_);
    core_.hub.publish(j);
    core_.scheduler.notify();
    to_proto(j, *response_);
    return {};
  }

  ServiceCore& core_;
  grpc::CallbackServerContext* ctx_;
  Caller caller_;
  v1::Job* response_;
  v1::SubmitRequest req_;
  v1::JobSpec spec_;
  bool check_crs_units_ = true;  // the job's settings: refuse a drive declared in feet or degrees
  std::optional<io::Trajectory> trajectory_;  // JobSpec.trajectory_csv as read
  std::string id_;
  std::size_t messages_ = 0;
  std::unique_ptr<UploadWriter> file_;
  std::vector<std::string> stored_;  // a drive of several files: those received and stored, in order
  std::unique_ptr<io::PointWriter> points_;
  std::string points_path_;
  std::uint64_t point_count_ = 0;
  Eigen::Vector3d batches_offset_ = Eigen::Vector3d::Zero();  ///< the stored LAS's offset (the first batch's origin, whole km)
  Sha256 hash_;
  std::string points_sha256_;  // a point stream's checksum sent after its last batch
  std::chrono::steady_clock::time_point t_start_;
  double commit_s_ = 0.0;
  std::uint64_t bytes_ = 0;
  bool holding_slot_ = false;
  bool accepted_ = false;
};

}  // namespace

grpc::ServerReadReactor<v1::SubmitRequest>* make_upload_reactor(ServiceCore& core, grpc::CallbackServerContext* ctx,
                                                                Caller caller, v1::Job* response) {
  return new UploadReactor(core, ctx, std::move(caller), response);
}

}  // namespace sscreg::server
