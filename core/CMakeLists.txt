# sscreg_core: the pipeline as a library (no gRPC, no server types).
add_library(sscreg_core
  base/status.cpp
  coarse/coarse.cpp
  coarse/features.cpp
  coarse/gror.cpp
  cloud/cloud.cpp
  drift/correction.cpp
  drift/drift_analysis.cpp
  fine/gicp.cpp
  fragment/fragmenter.cpp
  fragment/ssc.cpp
  fine/kdtree.cpp
  fine/planar_voxels.cpp
  fine/pv_gicp.cpp
  io/atomic_file.cpp
  io/byte_source.cpp
  io/field_map.cpp
  io/info.cpp
  io/las_header.cpp
  io/las_io.cpp
  io/laz/arith.cpp
  io/laz/items10.cpp
  io/laz/items14.cpp
  io/laz/laz.cpp
  io/line_reader.cpp
  io/pcd_io.cpp
  io/ply_io.cpp
  io/point_io.cpp
  io/text_io.cpp
  io/trajectory.cpp
  pipeline/register.cpp
  quality/m3c2.cpp
  quality/stable_patches.cpp
  preprocess/static_filter.cpp
  preprocess/voxel_grid.cpp
  reference/reference_index.cpp
  reference/tiles.cpp
  report/html_report.cpp
  sim/drift.cpp
  sim/evaluate.cpp
  sim/scene.cpp
  sim/urban_drive.cpp
)
target_include_directories(sscreg_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sscreg_core
  PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json
  PRIVATE TBB::tbb spdlog::spdlog Threads::Threads)
