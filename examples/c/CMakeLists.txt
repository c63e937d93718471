# Builds mesh_info and match_dense against an installed libldf:
#   cmake -S examples/c -B build/examples-c -DCMAKE_PREFIX_PATH=<ldf prefix>
#   cmake --build build/examples-c && build/examples-c/mesh_info [mesh.off]
#   build/examples-c/match_dense [MODEL A.off B.off OUT_PREFIX]
cmake_minimum_required(VERSION 3.16)
project(mesh_info LANGUAGES C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)

find_package(ldf 0.1 CONFIG REQUIRED)

# Against the shared library (libldf.so.<ABI>; CMake sets the RPATH in the build tree).
add_executable(mesh_info mesh_info.c)
target_link_libraries(mesh_info PRIVATE ldf::ldf)

# Against the static library: ldf::ldf_static also brings the system libraries that
# Rust's standard library needs (-lgcc_s -lpthread -ldl ...).
add_executable(mesh_info_static mesh_info.c)
target_link_libraries(mesh_info_static PRIVATE ldf::ldf_static)

# The dense map from C: two meshes (or a built-in pair), features, ldf_match_dense, the
# map as text and coloured PLYs.
add_executable(match_dense match_dense.c)
find_library(MATH_LIBRARY m)
target_link_libraries(match_dense PRIVATE ldf::ldf $<$<BOOL:${MATH_LIBRARY}>:${MATH_LIBRARY}>)

foreach(t mesh_info mesh_info_static match_dense)
  target_compile_options(${t} PRIVATE -Wall -Wextra -Wpedantic)
endforeach()
