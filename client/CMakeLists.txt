add_executable(sscreg main.cpp commands/info.cpp commands/convert.cpp commands/simulate.cpp commands/register.cpp commands/align.cpp)
target_link_libraries(sscreg PRIVATE sscreg_core CLI11::CLI11 spdlog::spdlog TBB::tbb)
