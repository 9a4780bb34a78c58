#include <Eigen/Core>
#include <pinocchio/config.hpp>
#include <nanobind/stl/string.h>
#include <string>

#include "bindings.hpp"

NB_MODULE(_engine, m) {
  m.doc() = "rcmbench's step engine (C++17: Eigen, pinocchio, daqp), see cpp/include/rcmbench";
  bind_records(m);
  bind_parts(m);
  bind_stepper(m);
  bind_threads(m);
  nb::dict info;  // what built this module (run.json's versions)
  info["build_type"] = RCMBENCH_BUILD_TYPE;
  info["cxx_flags"] = RCMBENCH_CXX_FLAGS;
  info["cxx_compiler"] = RCMBENCH_CXX_COMPILER;
  info["eigen"] = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
                  std::to_string(EIGEN_MINOR_VERSION);
  info["pinocchio"] = PINOCCHIO_VERSION;
  info["daqp"] = RCMBENCH_DAQP_VERSION;
  m.attr("build_info") = info;
#ifdef NDEBUG
  // Python's finalisation does not promise to free every object: the warnings are for debugging the
  // bindings, in a debug build
  nb::set_leak_warnings(false);
#endif
}
