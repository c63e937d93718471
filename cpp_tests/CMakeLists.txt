# C++ tests of the *installed* libldf package, with OpenMesh and CGAL as the mesh
# sources. Build against an install prefix:
#
#   cmake -S cpp_tests -B build/cpp_tests -DCMAKE_PREFIX_PATH=<ldf prefix>
#   cmake --build build/cpp_tests && ctest --test-dir build/cpp_tests --output-on-failure
#
# (scripts/test-all.sh does exactly this.) No test framework is downloaded: each test is
# an executable with the tiny assertion helper of ldf_test.hpp, returning nonzero on
# failure and printing every check.
cmake_minimum_required(VERSION 3.16)
project(ldf_cpp_tests LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # CGAL is very slow (and warns) without optimisation.
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# The package under test: ldf::ldf (libldf.so.<ABI>) and ldf::ldf_static (libldf.a).
find_package(ldf 0.1 CONFIG REQUIRED)
message(STATUS "ldf ${ldf_VERSION} (ABI ${LDF_ABI_VERSION}) from ${ldf_DIR}")

# Debian's libopenmesh-dev ships a CMake config (lib/<arch>/cmake/OpenMesh) with the
# imported targets OpenMeshCore and OpenMeshTools (no namespace, no version file).
# CONFIG mode, and before CGAL: CGAL's config puts a FindOpenMesh.cmake module of its own
# on CMAKE_MODULE_PATH, which module mode would pick up instead.
find_package(OpenMesh CONFIG REQUIRED)
if(NOT TARGET OpenMeshCore)
  message(FATAL_ERROR "OpenMesh's CMake config did not define OpenMeshCore")
endif()

# CGAL 5.5 is header-only; its config defines CGAL::CGAL (with Boost and GMP/MPFR).
find_package(CGAL CONFIG REQUIRED)
find_package(Threads REQUIRED)

set(LDF_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

# Strict warnings on our own code; third-party headers are included as system headers
# by their imported targets.
set(ldf_test_warnings -Wall -Wextra -Wpedantic)
# OpenMesh 9's VectorT leaves its default-constructed members uninitialised by design,
# which GCC 12 reports from inlined std::vector code even inside system headers.
set(ldf_openmesh_quiet -Wno-maybe-uninitialized)

function(ldf_add_test_exe name lib)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ${lib})
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_definitions(${name} PRIVATE "LDF_TEST_DATA_DIR=\"${LDF_TEST_DATA_DIR}\""
                                             "LDF_EXPECTED_VERSION=\"${ldf_VERSION}\"")
  target_compile_options(${name} PRIVATE ${ldf_test_warnings})
endfunction()

enable_testing()

# ---- OpenMesh files: OFF, binary PLY, OBJ (f64 and f32 entry points) ----------------
ldf_add_test_exe(test_openmesh_files ldf::ldf test_openmesh_files.cpp)
target_link_libraries(test_openmesh_files PRIVATE OpenMeshCore)
target_compile_options(test_openmesh_files PRIVATE ${ldf_openmesh_quiet})
# The same test linked statically, to prove ldf::ldf_static (libldf.a + Rust std's
# system libraries) links and runs.
ldf_add_test_exe(test_openmesh_files_static ldf::ldf_static test_openmesh_files.cpp)
target_link_libraries(test_openmesh_files_static PRIVATE OpenMeshCore)
target_compile_options(test_openmesh_files_static PRIVATE ${ldf_openmesh_quiet})

#                      name           file            V    F    chi loops components
foreach(spec "sphere_off;sphere.off;642;1280;2;0;1"
             "torus_ply;torus.ply;512;1024;0;0;1"
             "grid_hole_obj;grid_hole.obj;170;284;0;2;1"
             "two_pieces_off;two_pieces.off;168;328;2;0;2")
  list(POP_FRONT spec tname)
  add_test(NAME openmesh_${tname} COMMAND test_openmesh_files ${spec})
endforeach()
add_test(NAME openmesh_torus_ply_static COMMAND test_openmesh_files_static torus.ply 512 1024 0 0 1)
add_test(NAME openmesh_grid_hole_obj_static COMMAND test_openmesh_files_static grid_hole.obj 170 284 0 2 1)

# ---- spectrum and signatures of OpenMesh-loaded files ---------------------------------
ldf_add_test_exe(test_openmesh_spectrum ldf::ldf test_openmesh_spectrum.cpp)
target_link_libraries(test_openmesh_spectrum PRIVATE OpenMeshCore)
target_compile_options(test_openmesh_spectrum PRIVATE ${ldf_openmesh_quiet})
add_test(NAME openmesh_spectrum COMMAND test_openmesh_spectrum)
ldf_add_test_exe(test_openmesh_geodesic ldf::ldf test_openmesh_geodesic.cpp)
target_link_libraries(test_openmesh_geodesic PRIVATE OpenMeshCore)
target_compile_options(test_openmesh_geodesic PRIVATE ${ldf_openmesh_quiet})
add_test(NAME openmesh_geodesic COMMAND test_openmesh_geodesic)
ldf_add_test_exe(test_openmesh_codebook ldf::ldf test_openmesh_codebook.cpp)
target_link_libraries(test_openmesh_codebook PRIVATE OpenMeshCore Threads::Threads)
target_compile_options(test_openmesh_codebook PRIVATE ${ldf_openmesh_quiet})
add_test(NAME openmesh_codebook COMMAND test_openmesh_codebook)
# A model trained on a generated near-isometric family (written and read as PLY by
# OpenMesh), extraction, spectral matching against the known map, the model file, threads.
ldf_add_test_exe(test_model ldf::ldf test_model.cpp)
target_link_libraries(test_model PRIVATE OpenMeshCore Threads::Threads)
target_compile_options(test_model PRIVATE ${ldf_openmesh_quiet})
add_test(NAME openmesh_model COMMAND test_model)

# ---- recognition: a recognizer trained from OpenMesh-loaded shapes ----------------------
ldf_add_test_exe(test_recognizer ldf::ldf test_recognizer.cpp)
target_link_libraries(test_recognizer PRIVATE OpenMeshCore Threads::Threads)
target_compile_options(test_recognizer PRIVATE ${ldf_openmesh_quiet})
add_test(NAME openmesh_recognizer COMMAND test_recognizer)

# The dense map of an OpenMesh-loaded (and warped) torus to itself and to a shuffled copy.
ldf_add_test_exe(test_dense ldf::ldf test_dense.cpp)
target_link_libraries(test_dense PRIVATE OpenMeshCore)
target_compile_options(test_dense PRIVATE ${ldf_openmesh_quiet})
add_test(NAME openmesh_dense COMMAND test_dense)

# ---- cleaning of degenerate input (built in memory around an OpenMesh mesh) ----------
ldf_add_test_exe(test_degenerate ldf::ldf test_degenerate.cpp)
target_link_libraries(test_degenerate PRIVATE OpenMeshCore)
target_compile_options(test_degenerate PRIVATE ${ldf_openmesh_quiet})
add_test(NAME degenerate COMMAND test_degenerate)

# ---- CGAL Surface_mesh ----------------------------------------------------------------
ldf_add_test_exe(test_cgal ldf::ldf test_cgal.cpp)
target_link_libraries(test_cgal PRIVATE CGAL::CGAL)
add_test(NAME cgal_surface_mesh COMMAND test_cgal)

# ---- error paths ----------------------------------------------------------------------
ldf_add_test_exe(test_errors ldf::ldf test_errors.cpp)
target_link_libraries(test_errors PRIVATE Threads::Threads)
target_compile_options(test_errors PRIVATE -Werror)
add_test(NAME errors COMMAND test_errors)

# ---- the deep belief network on synthetic data (no mesh library needed) -------------
ldf_add_test_exe(test_dbn ldf::ldf test_dbn.cpp)
target_link_libraries(test_dbn PRIVATE Threads::Threads)
target_compile_options(test_dbn PRIVATE -Werror)
add_test(NAME dbn COMMAND test_dbn)

# ---- versions and ldf.h in several translation units (C++ and C), shared and static --
foreach(kind shared static)
  if(kind STREQUAL "shared")
    set(lib ldf::ldf)
    set(exe test_version)
  else()
    set(lib ldf::ldf_static)
    set(exe test_version_static)
  endif()
  ldf_add_test_exe(${exe} ${lib} test_version.cpp odr_a.cpp odr_b.cpp odr_c.c)
  target_compile_options(${exe} PRIVATE -Werror)
  add_test(NAME version_odr_${kind} COMMAND ${exe})
endforeach()

# ---- linkage: shared tests need libldf.so.<ABI>, static ones do not ------------------
find_program(LDF_READELF NAMES readelf "${CMAKE_READELF}")
if(LDF_READELF)
  foreach(pair "test_version;1" "test_openmesh_files;1" "test_version_static;0" "test_openmesh_files_static;0")
    list(GET pair 0 exe)
    list(GET pair 1 want)
    add_test(NAME linkage_${exe}
             COMMAND "${CMAKE_COMMAND}" "-DREADELF=${LDF_READELF}" "-DEXE=$<TARGET_FILE:${exe}>"
                     "-DSONAME=libldf.so.${LDF_ABI_VERSION}" "-DWANT=${want}"
                     -P "${CMAKE_CURRENT_SOURCE_DIR}/check_linkage.cmake")
  endforeach()
endif()
