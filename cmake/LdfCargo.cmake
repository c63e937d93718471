# Helpers for driving the Rust build of libldf from CMake.
#
#   ldf_read_cargo_manifest(<manifest> <version-var> <abi-var>)
#       The [package] version and [package.metadata.ldf] abi_major of Cargo.toml.
#   ldf_native_static_libs(<rustc> <list-var> <pc-var>)
#       The native libraries Rust's std needs when libldf.a is linked, as a CMake list
#       (for INTERFACE_LINK_LIBRARIES) and as a space-separated string (for ldf.pc).

include_guard(GLOBAL)

function(ldf_read_cargo_manifest manifest version_var abi_var)
  if(NOT EXISTS "${manifest}")
    message(FATAL_ERROR "ldf: ${manifest} not found")
  endif()
  # A line-by-line reader for the two keys we need: track the current [table] and match
  # `key = value` inside it. (Enough for Cargo.toml; not a general TOML parser.)
  file(STRINGS "${manifest}" lines)
  set(table "")
  set(version "")
  set(abi "")
  foreach(line IN LISTS lines)
    string(STRIP "${line}" line)
    if(line MATCHES "^\\[([^]]*)\\]")
      string(STRIP "${CMAKE_MATCH_1}" table)
    elseif(table STREQUAL "package" AND version STREQUAL ""
           AND line MATCHES "^version[ \t]*=[ \t]*\"([0-9]+\\.[0-9]+\\.[0-9]+)[^\"]*\"")
      set(version "${CMAKE_MATCH_1}")
    elseif(table STREQUAL "package.metadata.ldf" AND abi STREQUAL ""
           AND line MATCHES "^abi_major[ \t]*=[ \t]*([0-9]+)")
      set(abi "${CMAKE_MATCH_1}")
    endif()
  endforeach()
  if(version STREQUAL "")
    message(FATAL_ERROR "ldf: no `version = \"X.Y.Z\"` under [package] in ${manifest}")
  endif()
  if(abi STREQUAL "")
    message(FATAL_ERROR "ldf: no `abi_major = N` under [package.metadata.ldf] in ${manifest}")
  endif()
  set(${version_var} "${version}" PARENT_SCOPE)
  set(${abi_var} "${abi}" PARENT_SCOPE)
endfunction()

function(ldf_native_static_libs rustc list_var pc_var)
  set(fallback "-lgcc_s;-lutil;-lrt;-lpthread;-lm;-ldl;-lc")
  set(flags "")
  if(rustc)
    set(dir "${CMAKE_CURRENT_BINARY_DIR}/ldf-native-static-libs")
    file(MAKE_DIRECTORY "${dir}")
    file(WRITE "${dir}/empty.rs" "")
    execute_process(
      COMMAND "${rustc}" --crate-type staticlib --crate-name ldf_probe
              --print native-static-libs -o "${dir}/libldf_probe.a" "${dir}/empty.rs"
      WORKING_DIRECTORY "${dir}"
      RESULT_VARIABLE rc
      OUTPUT_VARIABLE out
      ERROR_VARIABLE err)
    # rustc prints "note: native-static-libs: -lgcc_s -lutil ..." on stderr.
    if(rc EQUAL 0 AND "${err}${out}" MATCHES "native-static-libs: ([^\r\n]*)")
      string(STRIP "${CMAKE_MATCH_1}" line)
      separate_arguments(flags UNIX_COMMAND "${line}")
    endif()
  endif()
  if(NOT flags)
    message(WARNING "ldf: could not ask rustc for its native static libraries "
                    "(rustc: '${rustc}'); using the usual Linux list: ${fallback}")
    set(flags "${fallback}")
  endif()

  # "-lfoo" -> "foo" so CMake treats them as libraries; anything else stays as it is.
  set(libs "")
  foreach(f IN LISTS flags)
    if(f MATCHES "^-l(.+)$")
      list(APPEND libs "${CMAKE_MATCH_1}")
    else()
      list(APPEND libs "${f}")
    endif()
  endforeach()
  list(JOIN flags " " pc)
  set(${list_var} "${libs}" PARENT_SCOPE)
  set(${pc_var} "${pc}" PARENT_SCOPE)
endfunction()
