# rcmbench's step engine (cpp/): C++17 with Eigen and pinocchio's headers (header-only: nothing of
# pinocchio is linked), daqp's C sources from its sdist, bound to Python by nanobind as
# rcmbench._engine. Built by scikit-build-core at `pip install`. Portable flags only: no -march, no
# -ffast-math in the engine, so a result does not depend on the x86-64 CPU that runs it.
cmake_minimum_required(VERSION 3.18)
project(rcmbench_engine LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(nanobind CONFIG REQUIRED)

# Eigen, pinocchio and Boost headers from their cmeel wheels (build requirements): the cmeel prefix
execute_process(COMMAND "${Python_EXECUTABLE}" -c "import cmeel, os; print(os.path.dirname(cmeel.__path__[0]))"
                OUTPUT_VARIABLE SITE OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmeel is not importable by ${Python_EXECUTABLE}: install the build requirements of pyproject.toml")
endif()
set(CMEEL_PREFIX "${SITE}/cmeel.prefix")
foreach(header pinocchio/multibody.hpp eigen3/Eigen/Core boost/version.hpp)
  if(NOT EXISTS "${CMEEL_PREFIX}/include/${header}")
    message(FATAL_ERROR "${CMEEL_PREFIX}/include/${header} is missing: pip install libpinocchio cmeel-eigen cmeel-boost")
  endif()
endforeach()

include(cmake/daqp.cmake)

file(GLOB ENGINE_SOURCES CONFIGURE_DEPENDS cpp/src/*.cpp cpp/src/*/*.cpp)
add_library(rcmbench_engine STATIC ${ENGINE_SOURCES})
target_include_directories(rcmbench_engine PUBLIC cpp/include)
target_include_directories(rcmbench_engine SYSTEM PUBLIC "${CMEEL_PREFIX}/include" "${CMEEL_PREFIX}/include/eigen3")
# pinocchio's headers as its own build uses them (its cmeel package's compile definitions)
target_compile_definitions(rcmbench_engine PUBLIC BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
                           BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS EIGEN_MPL2_ONLY)
target_link_libraries(rcmbench_engine PUBLIC daqp_static)
target_compile_options(rcmbench_engine PRIVATE -Wall -Wextra -Wno-unused-parameter)
# Eigen's headers parsed once for every file (each includes them through rcmbench/types.hpp)
target_precompile_headers(rcmbench_engine PRIVATE <Eigen/Core> <Eigen/Geometry> <Eigen/SVD> <memory> <string> <vector>)
# Compile time (2 cores): the small files in a few unity batches (Eigen's products instantiated once per batch,
# not per file: a third less CPU), pinocchio's one file alone (the longest compile, beside the batches). The
# code does not change: no -ffast-math, and baseline x86-64 has no FMA, so no batch can contract or reorder a
# floating-point operation (tests/sim/test_debug_build.py: an -O0 build gives the same traces, bitwise).
# A helper in an anonymous namespace must then have a name of its own across the files of a batch.
set_target_properties(rcmbench_engine PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 8)
set_source_files_properties(cpp/src/arm.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

file(GLOB BINDING_SOURCES CONFIGURE_DEPENDS cpp/bindings/*.cpp)
nanobind_add_module(_engine NB_STATIC ${BINDING_SOURCES})
target_link_libraries(_engine PRIVATE rcmbench_engine)
# the bindings and nanobind's own sources in one unity file each (so no precompiled header: one file would use
# it); daqp's C stays file by file: its flags allow reassociation, which inlining across its files could change
set_target_properties(_engine nanobind-static PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 16)
# what built it, for run.json's versions (rcmbench._engine.build_info)
string(TOUPPER "${CMAKE_BUILD_TYPE}" build_type)
target_compile_definitions(_engine PRIVATE RCMBENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
                           RCMBENCH_CXX_FLAGS="${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${build_type}}"
                           RCMBENCH_CXX_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
                           RCMBENCH_DAQP_VERSION="${DAQP_VERSION}")
install(TARGETS _engine LIBRARY DESTINATION rcmbench)
