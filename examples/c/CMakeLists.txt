# Builds mesh_info against an installed libldf:
#   cmake -S examples/c -B build/mesh_info -DCMAKE_PREFIX_PATH=<ldf prefix>
#   cmake --build build/mesh_info && build/mesh_info/mesh_info [mesh.off]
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

foreach(t mesh_info mesh_info_static)
  target_compile_options(${t} PRIVATE -Wall -Wextra -Wpedantic)
endforeach()
