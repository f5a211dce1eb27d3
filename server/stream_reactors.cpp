// WatchJob and Download: server-streaming reactors, plus reactors that finish at once.
#include <fstream>

#include "server/proto_convert.hpp"
#include "server/registration_service.hpp"

namespace sscreg::server {

template <typename R>
R* finished_reactor(const grpc::Status& status) {
  class Done final : public R {
   public:
    explicit Done(const grpc::Status& s) { this->Finish(s); }
    void OnDone() override { delete this; }
  };
  return new Done(status);
}
template grpc::ServerReadReactor<v1::SubmitRequest>* finished_reactor(const grpc::Status&);
template grpc::ServerWriteReactor<v1::JobEvent>* finished_reactor(const grpc::Status&);
template grpc::ServerWriteReactor<v1::DownloadChunk>* finished_reactor(const grpc::Status&);

namespace {

// Writes the job's state now, then every published change, until a terminal state is
// written. Only the newest pending snapshot is kept: a slow watcher skips intermediate
// progress, never the end.
class WatchReactor final : public grpc::ServerWriteReactor<v1::JobEvent> {
 public:
  WatchReactor(ServiceCore& core, const JobRecord& job) : core_(core) {
    // Lock order is hub -> reactor (publish calls offer): subscribe without holding mu_,
    // with the first write reserved so offers meanwhile wait in pending_.
    {
      std::lock_guard lock(mu_);
      writing_ = true;
    }
    token_ = core_.hub.subscribe(job.id, [this](const JobRecord& j) { offer(j); });
    // Re-read after subscribing so no change between the caller's read and now is missed.
    auto fresh = core_.store.get(job.id);
    std::lock_guard lock(mu_);
    write_locked(fresh.ok() ? *fresh : job);
  }
  void OnWriteDone(bool ok) override {
    std::lock_guard lock(mu_);
    writing_ = false;
    if (!ok) {
      finish_locked(grpc::Status(grpc::StatusCode::CANCELLED, "the watcher went away"));
      return;
    }
    if (ended_) {
      finish_locked(grpc::Status::OK);
      return;
    }
    if (pending_) {
      JobRecord j = std::move(*pending_);
      pending_.reset();
      write_locked(j);
    }
  }
  void OnCancel() override {
    std::lock_guard lock(mu_);
    if (!writing_) finish_locked(grpc::Status(grpc::StatusCode::CANCELLED, "cancelled"));
  }
  void OnDone() override {
    core_.hub.unsubscribe(token_);  // waits for a publish in progress
    delete this;
  }

 private:
  void offer(const JobRecord& j) {
    std::lock_guard lock(mu_);
    if (ended_ || finished_) return;
    if (writing_) {
      pending_ = j;
      return;
    }
    write_locked(j);
  }
  void write_locked(const JobRecord& j) {
    to_proto(j, *event_.mutable_job());
    ended_ = is_terminal(j.state);
    writing_ = true;
    StartWrite(&event_);
  }
  void finish_locked(const grpc::Status& s) {
    if (finished_) return;
    finished_ = true;
    Finish(s);
  }

  ServiceCore& core_;
  std::mutex mu_;
  std::uint64_t token_ = 0;
  v1::JobEvent event_;
  std::optional<JobRecord> pending_;
  bool writing_ = false, ended_ = false, finished_ = false;
};

class DownloadReactor final : public grpc::ServerWriteReactor<v1::DownloadChunk> {
 public:
  explicit DownloadReactor(const std::string& path) : in_(path, std::ios::binary) {
    if (!in_) {
      Finish(grpc::Status(grpc::StatusCode::DATA_LOSS, path + ": the artefact is missing"));
      return;
    }
    in_.seekg(0, std::ios::end);
    total_ = static_cast<std::uint64_t>(in_.tellg());
    in_.seekg(0);
    chunk_.set_total_size(total_);
    next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
      return;
    }
    chunk_.clear_total_size();
    next();
  }
  void OnDone() override { delete this; }

 private:
  void next() {
    std::string* buf = chunk_.mutable_data();
    buf->resize(1u << 20);
    in_.read(buf->data(), static_cast<std::streamsize>(buf->size()));
    buf->resize(static_cast<std::size_t>(in_.gcount()));
    if (buf->empty() && sent_ > 0) {
      Finish(grpc::Status::OK);
      return;
    }
    sent_ += buf->size();
    StartWrite(&chunk_);
    if (buf->empty()) sent_ = 1;  // an empty file: one empty chunk, then the end
  }

  std::ifstream in_;
  std::uint64_t total_ = 0, sent_ = 0;
  v1::DownloadChunk chunk_;
};

}  // namespace

grpc::ServerWriteReactor<v1::JobEvent>* make_watch_reactor(ServiceCore& core, const JobRecord& job) {
  return new WatchReactor(core, job);
}

grpc::ServerWriteReactor<v1::DownloadChunk>* make_download_reactor(const std::string& path) {
  return new DownloadReactor(path);
}

}  // namespace sscreg::server
