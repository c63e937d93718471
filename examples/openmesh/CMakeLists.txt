# OpenMesh -> libldf examples, against an installed libldf:
#   cmake -S examples/openmesh -B build/mesh_info_openmesh -DCMAKE_PREFIX_PATH=<ldf prefix>
#   cmake --build build/mesh_info_openmesh && build/mesh_info_openmesh/mesh_info_openmesh mesh.off
cmake_minimum_required(VERSION 3.16)
project(mesh_info_openmesh LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(ldf 0.1 CONFIG REQUIRED)
# Debian/Ubuntu libopenmesh-dev: a CMake config with the targets OpenMeshCore, OpenMeshTools.
find_package(OpenMesh CONFIG REQUIRED)

add_executable(mesh_info_openmesh mesh_info_openmesh.cpp)
target_link_libraries(mesh_info_openmesh PRIVATE ldf::ldf OpenMeshCore)

# Correspondence between two meshes with a trained model, written as coloured PLY files:
#   build/mesh_info_openmesh/match_openmesh model.ldf a.ply b.ply out   # -> out_a.ply, out_b.ply
add_executable(match_openmesh match_openmesh.cpp)
target_link_libraries(match_openmesh PRIVATE ldf::ldf OpenMeshCore)
