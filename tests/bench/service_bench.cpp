// Service benchmark against a running sscregd (tests/bench/service.sh starts one):
//   upload throughput over loopback, and GetJob latency at a paced request rate while jobs run.
// Usage: bench_service --server HOST:PORT --drive FILE [--trajectory T] [--uploads N]
//        [--rate 200] [--seconds 10] [--jobs 2]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>

#include "client/grpc_client.hpp"

using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  CLI::App app{"sscregd service benchmark"};
  sscreg::client::Connection conn;
  std::string drive, trajectory;
  int uploads = 3, rate = 200, seconds = 10, jobs = 2;
  app.add_option("--server", conn.address)->required();
  app.add_option("--drive", drive)->required();
  app.add_option("--trajectory", trajectory);
  app.add_option("--uploads", uploads);
  app.add_option("--rate", rate, "GetJob requests per second");
  app.add_option("--seconds", seconds);
  app.add_option("--jobs", jobs, "Jobs kept running during the latency run");
  CLI11_PARSE(app, argc, argv);
  auto c = std::move(sscreg::client::RemoteClient::connect(conn)).value();
  const double mb = static_cast<double>(std::filesystem::file_size(drive)) / 1e6;

  // 1. Uploads: wall time of Submit (client hash excluded: it is computed before the stream).
  auto sha = sscreg::client::sha256_file(drive);
  std::vector<double> mbs;
  for (int i = 0; i < uploads; ++i) {
    sscreg::v1::SubmitRequest spec;
    spec.mutable_spec()->set_name("bench upload");
    spec.mutable_spec()->set_expected_size(std::filesystem::file_size(drive));
    spec.mutable_spec()->set_sha256(*sha);
    spec.mutable_spec()->mutable_options()->set_priority(-1);
    std::FILE* f = std::fopen(drive.c_str(), "rb");
    const auto t0 = Clock::now();
    grpc::ClientContext ctx;
    sscreg::v1::Job job;
    auto w = c->stub().Submit(&ctx, &job);
    w->Write(spec);
    sscreg::v1::SubmitRequest chunk;
    std::string* buf = chunk.mutable_chunk();
    while (true) {
      buf->resize(1 << 20);
      const std::size_t n = std::fread(buf->data(), 1, buf->size(), f);
      if (n == 0) break;
      buf->resize(n);
      if (!w->Write(chunk)) break;
    }
    w->WritesDone();
    const grpc::Status s = w->Finish();
    const double sec = std::chrono::duration<double>(Clock::now() - t0).count();
    std::fclose(f);
    if (!s.ok()) {
      std::fprintf(stderr, "upload failed: %s\n", s.error_message().c_str());
      return 1;
    }
    mbs.push_back(mb / sec);
    std::printf("upload %d: %.1f MB in %.3f s = %.0f MB/s (job %s)\n", i, mb, sec, mb / sec, job.id().c_str());
    (void)c->cancel(job.id());
  }
  std::sort(mbs.begin(), mbs.end());
  std::printf("upload median: %.0f MB/s\n", mbs[mbs.size() / 2]);

  // 2. GetJob latency at a paced rate while `jobs` jobs run.
  std::vector<std::string> running;
  for (int i = 0; i < jobs; ++i) {
    sscreg::client::SubmitArgs a;
    a.file = drive;
    a.trajectory = trajectory;
    a.name = "bench load";
    auto j = c->submit(a);
    if (!j.ok()) return 1;
    running.push_back(j->id());
  }
  for (int i = 0; i < 400; ++i) {  // wait until they run
    if (c->get(running[0])->state() == sscreg::v1::JOB_STATE_RUNNING) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::vector<double> lat;
  const auto period = std::chrono::duration<double>(1.0 / rate);
  const auto start = Clock::now();
  int busy_samples = 0;
  for (int k = 0; k < rate * seconds; ++k) {
    std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(period * k));
    const auto t0 = Clock::now();
    auto j = c->get(running[static_cast<std::size_t>(k) % running.size()]);
    lat.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (j.ok() && j->state() == sscreg::v1::JOB_STATE_RUNNING) ++busy_samples;
  }
  std::sort(lat.begin(), lat.end());
  auto pct = [&](double p) { return lat[std::min(lat.size() - 1, static_cast<std::size_t>(p * static_cast<double>(lat.size())))]; };
  std::printf("GetJob at %d/s for %d s (%zu requests, %d saw a running job): p50 %.3f ms, p99 %.3f ms, max %.3f ms\n", rate,
              seconds, lat.size(), busy_samples, pct(0.50), pct(0.99), lat.back());
  for (const auto& id : running) (void)c->cancel(id);
  return 0;
}
