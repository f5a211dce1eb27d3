// LAZ codec throughput (docs/BENCHMARKS.md): for each LAZ file given, decode every chunk
// with the chunk codec alone (points/s on 1 thread and on N threads across chunks), the
// whole reader (chunks to a cloud, as `sscreg register` reads), and encoding the decoded
// records again; plus the compression ratio.
//   bench_laz FILE.laz... [--threads N] [--repeat R]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "core/io/byte_source.hpp"
#include "core/io/las_header.hpp"
#include "core/io/laz/laz.hpp"
#include "core/io/point_io.hpp"

namespace {

using namespace sscreg;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

struct File {
  std::vector<std::uint8_t> bytes;
  io::las::LasHeader header;
  io::laz::LazVlr vlr;
  std::vector<io::laz::Chunk> chunks;
};

bool load(const std::string& path, File& f) {
  auto src = io::open_file_source(path);
  if (!src.ok()) return false;
  f.bytes.resize((*src)->size());
  if (!(*src)->read_exact(0, std::as_writable_bytes(std::span(f.bytes)), "file").ok()) return false;
  auto h = io::las::read_header(**src);
  if (!h.ok() || !h->compressed) {
    std::fprintf(stderr, "%s: not a LAZ file\n", path.c_str());
    return false;
  }
  f.header = *h;
  for (const auto& v : h->vlrs)
    if (v.user_id == "laszip encoded" && v.record_id == 22204) f.vlr = *io::laz::parse_vlr(v.data, path);
  std::int64_t table;
  std::memcpy(&table, f.bytes.data() + h->offset_to_points, 8);
  std::uint32_t count;
  std::memcpy(&count, f.bytes.data() + table + 4, 4);
  const std::uint64_t first = h->offset_to_points + 8u;
  auto chunks = io::laz::decode_chunk_table(
      std::span<const std::uint8_t>(f.bytes.data() + table + 8, f.bytes.size() - table - 8), count,
      f.vlr.chunk_size == io::laz::LazVlr::kVariableChunks, first, h->point_count, f.vlr.chunk_size,
      static_cast<std::uint64_t>(table) - first, path);
  if (!chunks.ok()) {
    std::fprintf(stderr, "%s\n", chunks.status().to_string().c_str());
    return false;
  }
  f.chunks = *chunks;
  return true;
}

// Decodes every chunk into `records`; returns seconds.
double decode_all(const File& f, std::vector<std::uint8_t>& records) {
  const std::size_t rl = f.header.record_length;
  records.resize(static_cast<std::size_t>(f.header.point_count) * rl);
  std::vector<std::uint64_t> at(f.chunks.size());
  for (std::size_t i = 1; i < f.chunks.size(); ++i) at[i] = at[i - 1] + f.chunks[i - 1].points;
  tbb::enumerable_thread_specific<std::unique_ptr<io::laz::ChunkCodec>> codecs;
  const auto t0 = Clock::now();
  tbb::parallel_for(std::size_t{0}, f.chunks.size(), [&](std::size_t i) {
    auto& c = codecs.local();
    if (!c) c = std::make_unique<io::laz::ChunkCodec>(f.vlr);
    const auto& ch = f.chunks[i];
    const Status s = c->decode(std::span<const std::uint8_t>(f.bytes.data() + ch.offset, ch.bytes), ch.points,
                               records.data() + at[i] * rl);
    if (!s.ok()) std::fprintf(stderr, "chunk %zu: %s\n", i, s.to_string().c_str());
  });
  return seconds_since(t0);
}

double encode_all(const File& f, const std::vector<std::uint8_t>& records, std::size_t* bytes) {
  const std::size_t rl = f.header.record_length;
  std::vector<std::uint64_t> at(f.chunks.size());
  for (std::size_t i = 1; i < f.chunks.size(); ++i) at[i] = at[i - 1] + f.chunks[i - 1].points;
  std::vector<std::vector<std::uint8_t>> out(f.chunks.size());
  tbb::enumerable_thread_specific<std::unique_ptr<io::laz::ChunkCodec>> codecs;
  const auto t0 = Clock::now();
  tbb::parallel_for(std::size_t{0}, f.chunks.size(), [&](std::size_t i) {
    auto& c = codecs.local();
    if (!c) c = std::make_unique<io::laz::ChunkCodec>(f.vlr);
    c->encode(records.data() + at[i] * rl, f.chunks[i].points, out[i]);
  });
  const double s = seconds_since(t0);
  *bytes = 0;
  for (const auto& o : out) *bytes += o.size();
  return s;
}

double read_cloud_seconds(const std::string& path) {
  const auto t0 = Clock::now();
  auto r = io::open_reader(path);
  if (!r.ok()) return -1;
  cloud::Cloud batch;
  while (true) {
    auto n = (*r)->read(batch, 1u << 20);
    if (!n.ok() || *n == 0) break;
  }
  return seconds_since(t0);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> files;
  int threads = 2, repeat = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--threads" && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (a == "--repeat" && i + 1 < argc) repeat = std::atoi(argv[++i]);
    else files.push_back(a);
  }
  std::printf("| file | format | points | chunks | ratio | decode 1 thread Mpts/s | decode %d threads Mpts/s | "
              "reader to cloud %d threads Mpts/s | encode 1 thread Mpts/s |\n", threads, threads);
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& path : files) {
    File f;
    if (!load(path, f)) return 1;
    const double n = static_cast<double>(f.header.point_count);
    std::vector<std::uint8_t> records;
    double d1 = 1e30, dn = 1e30, rc = 1e30, e1 = 1e30;
    std::size_t coded = 0;
    for (int r = 0; r < repeat; ++r) {
      {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        d1 = std::min(d1, decode_all(f, records));
        e1 = std::min(e1, encode_all(f, records, &coded));
      }
      tbb::global_control many(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
      dn = std::min(dn, decode_all(f, records));
      rc = std::min(rc, read_cloud_seconds(path));
    }
    const double ratio = n * f.header.record_length / static_cast<double>(f.bytes.size());
    std::printf("| %s | %u | %.0f | %zu | %.2f | %.2f | %.2f | %.2f | %.2f |\n",
                path.substr(path.find_last_of('/') + 1).c_str(), f.header.point_format, n, f.chunks.size(), ratio,
                n / d1 / 1e6, n / dn / 1e6, n / rc / 1e6, n / e1 / 1e6);
  }
  return 0;
}
