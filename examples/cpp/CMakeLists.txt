# examples/cpp built with CMake against an install of nmpc-decomp (bash ci/install.sh PREFIX):
#   cmake -S examples/cpp -B build -DCMAKE_PREFIX_PATH=PREFIX [-DNMPC_DECOMP_STATIC=ON]
#   cmake --build build && build/paper_motion_cpp [CONFIG.toml]
# ci/c-examples.sh builds and runs it both ways (docs/c-api.md, "CMake").
cmake_minimum_required(VERSION 3.16)
project(nmpc_decomp_examples LANGUAGES CXX)

option(NMPC_DECOMP_STATIC "link libnmpc_decomp.a (nmpc_decomp::nmpc_decomp_static)" OFF)

find_package(nmpc_decomp 0.1 CONFIG REQUIRED)

add_executable(paper_motion_cpp paper_motion.cpp)
target_compile_features(paper_motion_cpp PRIVATE cxx_std_17)
target_compile_options(paper_motion_cpp PRIVATE -Wall -Wextra -Werror)
if(NMPC_DECOMP_STATIC)
  target_link_libraries(paper_motion_cpp PRIVATE nmpc_decomp::nmpc_decomp_static)
else()
  target_link_libraries(paper_motion_cpp PRIVATE nmpc_decomp::nmpc_decomp)
endif()
