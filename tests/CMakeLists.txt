find_package(GTest REQUIRED)
include(GoogleTest)
# Unit tests: one binary per core room.
