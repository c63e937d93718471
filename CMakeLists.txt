# CMake packaging of libldf (the Rust crate in this directory) for C and C++ users.
#
#   cmake -S . -B build/cmake -DCMAKE_INSTALL_PREFIX=/opt/ldf
#   cmake --build build/cmake            # runs `cargo build --release --lib`
#   cmake --install build/cmake
#
# Installs lib/libldf.so.<ABI> (+ the libldf.so symlink), lib/libldf.a, include/ldf.h,
# lib/cmake/ldf/{ldfConfig,ldfConfigVersion}.cmake (targets ldf::ldf, ldf::ldf_static)
# and lib/pkgconfig/ldf.pc. Consumers: find_package(ldf CONFIG REQUIRED) or
# pkg-config ldf; see examples/.
#
# Where the Rust build goes: cargo's own target directory of this repository
# (<repo>/target, i.e. target/release/libldf.so for the default profile), so that
# `cargo build`, `cargo test` and this CMake build share one set of compiled
# dependencies instead of compiling faer & co. twice. Override with
# -DLDF_CARGO_TARGET_DIR=<dir> (e.g. ${CMAKE_BINARY_DIR}/cargo for a fully separate
# build). The CMake build directory only holds generated files.
cmake_minimum_required(VERSION 3.16)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(LdfCargo)

# Version and ABI come from Cargo.toml, the single source of truth (the header script and
# build.rs read the same two keys).
ldf_read_cargo_manifest("${CMAKE_CURRENT_SOURCE_DIR}/Cargo.toml" LDF_VERSION LDF_ABI_MAJOR)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${CMAKE_CURRENT_SOURCE_DIR}/Cargo.toml")

# C is enabled only so GNUInstallDirs and the platform checks know the target; nothing
# here is compiled by CMake.
project(ldf VERSION ${LDF_VERSION} LANGUAGES C
        DESCRIPTION "Local deep features on triangle meshes (C API of the Rust crate ldf)")

if(NOT CMAKE_SYSTEM_NAME STREQUAL "Linux")
  message(WARNING "ldf: this packaging is written and tested for Linux (.so/.a names, SONAME); "
                  "${CMAKE_SYSTEM_NAME} is untested.")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# ---- options ------------------------------------------------------------------------
set(LDF_CARGO_PROFILE "release" CACHE STRING
    "Cargo profile to build (release, dev, or a custom [profile.*] of Cargo.toml)")
set(LDF_CARGO_TARGET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/target" CACHE PATH
    "Cargo target directory (default: the repository's target/, shared with plain cargo)")
set(LDF_CARGO_FLAGS "" CACHE STRING
    "Extra arguments for `cargo build` (a ;-list, e.g. --locked;--offline)")

find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin")
find_program(RUSTC_EXECUTABLE rustc HINTS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin")
if(NOT CARGO_EXECUTABLE)
  message(FATAL_ERROR "ldf: cargo not found (install Rust from rustup.rs, or set CARGO_EXECUTABLE)")
endif()

# cargo puts profile `dev` under debug/, every other profile under a folder of its name.
if(LDF_CARGO_PROFILE STREQUAL "dev")
  set(_ldf_profile_dir debug)
else()
  set(_ldf_profile_dir "${LDF_CARGO_PROFILE}")
endif()
set(LDF_CARGO_OUTPUT_DIR "${LDF_CARGO_TARGET_DIR}/${_ldf_profile_dir}")
set(LDF_SHARED_BUILT "${LDF_CARGO_OUTPUT_DIR}/libldf.so")
set(LDF_STATIC_BUILT "${LDF_CARGO_OUTPUT_DIR}/libldf.a")
set(LDF_SONAME "libldf.so.${LDF_ABI_MAJOR}")

# The libraries Rust's std needs when libldf.a is linked into a C/C++ program.
ldf_native_static_libs("${RUSTC_EXECUTABLE}" LDF_NATIVE_STATIC_LIBS LDF_NATIVE_STATIC_LIBS_PC)

message(STATUS "ldf ${LDF_VERSION}, ABI ${LDF_ABI_MAJOR} (SONAME ${LDF_SONAME})")
message(STATUS "ldf: cargo profile '${LDF_CARGO_PROFILE}' -> ${LDF_CARGO_OUTPUT_DIR}")
message(STATUS "ldf: native static libs: ${LDF_NATIVE_STATIC_LIBS_PC}")

# ---- the Rust build -----------------------------------------------------------------
# Always out of date: cargo decides what to rebuild. build.rs sets the SONAME.
add_custom_target(ldf_cargo ALL
  COMMAND "${CMAKE_COMMAND}" -E env "CARGO_TARGET_DIR=${LDF_CARGO_TARGET_DIR}"
          "${CARGO_EXECUTABLE}" build --lib --profile "${LDF_CARGO_PROFILE}" ${LDF_CARGO_FLAGS}
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  BYPRODUCTS "${LDF_SHARED_BUILT}" "${LDF_STATIC_BUILT}"
  COMMENT "cargo build --lib --profile ${LDF_CARGO_PROFILE} (target dir ${LDF_CARGO_TARGET_DIR})"
  USES_TERMINAL
  VERBATIM)

# ---- install ------------------------------------------------------------------------
# The shared library goes in as libldf.so.<ABI> (its SONAME) with the development
# symlink libldf.so -> libldf.so.<ABI> (made here, installed as a link).
file(CREATE_LINK "${LDF_SONAME}" "${CMAKE_CURRENT_BINARY_DIR}/libldf.so" SYMBOLIC)
install(FILES "${LDF_SHARED_BUILT}"
        DESTINATION "${CMAKE_INSTALL_LIBDIR}"
        RENAME "${LDF_SONAME}"
        PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE
                    WORLD_READ WORLD_EXECUTE)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/libldf.so" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${LDF_STATIC_BUILT}" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${CMAKE_CURRENT_SOURCE_DIR}/include/ldf.h"
        DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")

# CMake package: relocatable (paths are relative to the installed config file through
# PACKAGE_PREFIX_DIR).
set(LDF_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/ldf")
configure_package_config_file(
  "${CMAKE_CURRENT_SOURCE_DIR}/cmake/ldfConfig.cmake.in"
  "${CMAKE_CURRENT_BINARY_DIR}/ldfConfig.cmake"
  INSTALL_DESTINATION "${LDF_INSTALL_CMAKEDIR}"
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_LIBDIR)

# Compatibility follows Cargo's semver rules, which the crate's releases obey:
#  - while the version is 0.x, a minor bump (0.1 -> 0.2) may break the API and a patch
#    (0.1.0 -> 0.1.3) may not, so a request for 0.1 accepts any 0.1.y >= the one asked
#    for and nothing else: SameMinorVersion. (ExactVersion would refuse compatible bug-fix
#    releases; SameMajorVersion would accept 0.2 for 0.1, which Cargo treats as breaking.)
#  - from 1.0 on, SameMajorVersion.
# The ABI (the SONAME) is versioned separately by abi_major.
if(PROJECT_VERSION_MAJOR EQUAL 0)
  set(_ldf_compat SameMinorVersion)
else()
  set(_ldf_compat SameMajorVersion)
endif()
write_basic_package_version_file(
  "${CMAKE_CURRENT_BINARY_DIR}/ldfConfigVersion.cmake"
  VERSION "${PROJECT_VERSION}"
  COMPATIBILITY ${_ldf_compat})
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/ldfConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/ldfConfigVersion.cmake"
        DESTINATION "${LDF_INSTALL_CMAKEDIR}")

# pkg-config file, relocatable through ${pcfiledir}.
set(_ldf_pcdir "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
if(IS_ABSOLUTE "${_ldf_pcdir}")
  set(LDF_PC_PREFIX "${CMAKE_INSTALL_PREFIX}")
else()
  file(RELATIVE_PATH _ldf_up "/prefix/${_ldf_pcdir}" "/prefix")
  string(REGEX REPLACE "/$" "" _ldf_up "${_ldf_up}")
  set(LDF_PC_PREFIX "\${pcfiledir}/${_ldf_up}")
endif()
foreach(_d LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${_d}}")
    set(LDF_PC_${_d} "${CMAKE_INSTALL_${_d}}")
  else()
    set(LDF_PC_${_d} "\${prefix}/${CMAKE_INSTALL_${_d}}")
  endif()
endforeach()
configure_file("${CMAKE_CURRENT_SOURCE_DIR}/cmake/ldf.pc.in"
               "${CMAKE_CURRENT_BINARY_DIR}/ldf.pc" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/ldf.pc" DESTINATION "${_ldf_pcdir}")
