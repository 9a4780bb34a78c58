# daqp's C sources, taken from its sdist at build time (never copied into this repository):
# DAQP_SDIST names a downloaded daqp-<version>.tar.gz (offline builds), else pip downloads it from the
# package index pip is configured with. The archive's SHA-256 is checked before it is used.
set(DAQP_VERSION 0.11.0)
set(DAQP_SHA256 2f27baf18d2acca14186498e651b34e0bed455627e777d3fd8ba655e7e40f920)
set(DAQP_SDIST "" CACHE FILEPATH "daqp-${DAQP_VERSION}.tar.gz (default: downloaded by pip)")
set(daqp_dir "${CMAKE_BINARY_DIR}/daqp")
if(NOT DAQP_SDIST)
  set(DAQP_SDIST "${daqp_dir}/daqp-${DAQP_VERSION}.tar.gz")
  if(NOT EXISTS "${DAQP_SDIST}")
    message(STATUS "downloading daqp ${DAQP_VERSION}'s sdist with pip")
    execute_process(COMMAND "${Python_EXECUTABLE}" -m pip download --quiet --no-deps --no-binary daqp
                            "daqp==${DAQP_VERSION}" -d "${daqp_dir}" RESULT_VARIABLE rc)
    if(NOT rc EQUAL 0)
      message(FATAL_ERROR "pip could not download daqp ${DAQP_VERSION}'s sdist; download it yourself "
                          "(pip download --no-deps --no-binary daqp daqp==${DAQP_VERSION}) and pass "
                          "-C cmake.define.DAQP_SDIST=/path/to/daqp-${DAQP_VERSION}.tar.gz")
    endif()
  endif()
endif()
file(SHA256 "${DAQP_SDIST}" sha)
if(NOT sha STREQUAL DAQP_SHA256)
  message(FATAL_ERROR "${DAQP_SDIST}: SHA-256 ${sha}, expected ${DAQP_SHA256} (daqp ${DAQP_VERSION}'s sdist)")
endif()
set(daqp_src "${daqp_dir}/daqp-${DAQP_VERSION}/csrc")
if(NOT EXISTS "${daqp_src}/include/api.h")
  file(ARCHIVE_EXTRACT INPUT "${DAQP_SDIST}" DESTINATION "${daqp_dir}")
endif()
file(GLOB DAQP_C "${daqp_src}/src/*.c")
add_library(daqp_static STATIC ${DAQP_C})
target_include_directories(daqp_static SYSTEM PUBLIC "${daqp_src}/include")
# the flags of daqp's own wheel (its setup.py), less its timing (PROFILING): IEEE-portable, no -march
target_compile_options(daqp_static PRIVATE -O3 -fassociative-math -fno-signed-zeros -fno-trapping-math -w)
