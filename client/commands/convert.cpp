// sscreg convert IN OUT: between LAS, LAZ, PLY, PCD and text, attributes kept where OUT can hold them.
// LAS/LAZ to LAS/LAZ copies the point records bit for bit (compressing or decompressing).
#include <cstdio>

#include "client/commands/commands.hpp"
#include "client/commands/progress.hpp"
#include "core/io/byte_source.hpp"
#include "core/io/las_header.hpp"
#include "core/io/las_io.hpp"
#include "core/io/point_io.hpp"

namespace sscreg::cli {

namespace {
struct ConvertArgs {
  std::string in, out, columns, las_version;
  bool ascii = false;
};

bool is_las_family(io::Format f) { return f == io::Format::kLas || f == io::Format::kLaz; }

/// LAS/LAZ in and out with the same point layout: the records are copied unchanged.
int copy_las(const ConvertArgs& a, bool compress) {
  ProgressLine bar("convert " + a.in, stderr_is_tty());
  auto copied = io::las::copy_records(a.in, a.out, compress, [&](std::uint64_t done, std::uint64_t total) {
    bar.update(done, total);
  });
  bar.finish();
  if (!copied.ok()) {
    print_error(copied.status().message());
    return copied.status().code() == Code::kInvalidArgument || copied.status().code() == Code::kDataLoss ? kBadInput
                                                                                                        : kFailure;
  }
  std::fprintf(stderr, "sscreg: wrote %llu points to %s (%.1f MB -> %.1f MB, ratio %.2f)\n",
               static_cast<unsigned long long>(copied->points), a.out.c_str(), copied->bytes_in / 1e6,
               copied->bytes_out / 1e6,
               copied->bytes_out > 0 ? static_cast<double>(copied->bytes_in) / static_cast<double>(copied->bytes_out) : 0.0);
  return kOk;
}

int run_convert(const ConvertArgs& a) {
  const io::Format out_format = io::format_from_extension(a.out);
  if (a.las_version.empty() && is_las_family(out_format)) {
    if (auto src = io::open_file_source(a.in); src.ok() && is_las_family(io::detect_format(**src))) {
      const auto h = io::las::read_header(**src);
      // Waveform formats are rewritten without their packets through the general path.
      if (h.ok() && io::las::writable_layout(*h).point_format == h->point_format)
        return copy_las(a, out_format == io::Format::kLaz);
    }
  }
  io::ReadOptions ropts;
  ropts.text.columns = a.columns;
  auto reader = io::open_reader(a.in, ropts);
  if (!reader.ok()) {
    print_error(reader.status().message());
    return kBadInput;
  }
  const io::CloudInfo& info = (*reader)->info();
  io::WriteOptions wopts;
  wopts.ascii = a.ascii;
  wopts.xyz_double = info.xyz_double;
  wopts.scale = info.scale;
  if (info.las) {
    wopts.las = io::las::writable_layout(*info.las);
  } else {
    Eigen::Vector3d offset = (info.origin / 1000.0).array().round() * 1000.0;
    wopts.las = io::las::choose_layout(info.attrs, offset);
    if (info.scale && info.format == io::Format::kText) wopts.las->scale = info.scale->cwiseMax(1e-6);
  }
  if (a.las_version == "1.4" && wopts.las->version_minor != 4) {
    const auto extra = wopts.las->extra_bytes();
    wopts.las->version_minor = 4;
    wopts.las->point_format = wopts.las->has_nir() ? 8 : (wopts.las->has_rgb() ? 7 : 6);
    wopts.las->record_length = static_cast<std::uint16_t>(io::las::standard_record_length(wopts.las->point_format) + extra);
  }
  auto writer = io::open_writer(a.out, wopts);
  if (!writer.ok()) {
    print_error(writer.status().message());
    return kFailure;
  }
  cloud::Cloud batch;
  std::uint64_t n = 0;
  ProgressLine bar("convert " + a.in, stderr_is_tty());
  while (true) {
    auto got = (*reader)->read(batch, 1u << 20);
    if (!got.ok()) {
      print_error(got.status().message());
      return kBadInput;
    }
    if (*got == 0) break;
    if (auto s = (*writer)->write(batch); !s.ok()) {
      // Points the output cannot hold (a LAS file's 32-bit integers at its scale and offset)
      // are the input's, not a failure of ours.
      if (s.code() == Code::kInvalidArgument) {
        print_error(s.message() + (is_las_family(out_format) ? "; the input spans more than a LAS file holds at that scale: write .ply or .pcd, which keep doubles" : ""));
        return kBadInput;
      }
      print_error(s.message());
      return kFailure;
    }
    n += *got;
    bar.update(n, info.point_count.value_or(0));
  }
  bar.finish();
  if (auto s = (*writer)->close(); !s.ok()) {
    print_error(s.message());
    return kFailure;
  }
  std::fprintf(stderr, "sscreg: wrote %llu points to %s\n", static_cast<unsigned long long>(n), a.out.c_str());
  return kOk;
}
}  // namespace

Command add_convert(CLI::App& app) {
  auto* sub = app.add_subcommand("convert", "Convert between LAS, LAZ, PLY, PCD and XYZ/CSV/TXT (by extension); LAS<->LAZ is lossless");
  auto a = std::make_shared<ConvertArgs>();
  sub->add_option("input", a->in, "Input file")->required();
  sub->add_option("output", a->out, "Output file (.las .laz .ply .pcd .xyz .csv .txt)")->required();
  sub->add_option("--columns", a->columns, "Text input: column names, e.g. x,y,z,intensity");
  sub->add_flag("--ascii", a->ascii, "PLY/PCD output: ascii instead of binary");
  sub->add_option("--las-version", a->las_version, "LAS output: force 1.4 (point formats 6-8)")->check(CLI::IsMember({"1.4"}));
  return {sub, [a] { return run_convert(*a); }};
}

}  // namespace sscreg::cli
