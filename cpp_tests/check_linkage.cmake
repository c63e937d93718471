# ctest helper: checks whether EXE's dynamic section lists SONAME as NEEDED (WANT=1) or
# not (WANT=0). Run as: cmake -DREADELF=... -DEXE=... -DSONAME=... -DWANT=0|1 -P this
execute_process(COMMAND "${READELF}" -d "${EXE}" OUTPUT_VARIABLE out RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "readelf -d ${EXE} failed")
endif()
string(FIND "${out}" "[${SONAME}]" at)
if(WANT AND at EQUAL -1)
  message(FATAL_ERROR "${EXE} does not need ${SONAME}:\n${out}")
elseif(NOT WANT AND NOT at EQUAL -1)
  message(FATAL_ERROR "${EXE} needs ${SONAME} but should link libldf.a:\n${out}")
endif()
string(REGEX MATCHALL "NEEDED[^\n]*" needed "${out}")
message(STATUS "ok: ${EXE} ${SONAME} needed=${WANT}; ${needed}")
