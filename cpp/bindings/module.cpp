#include "bindings.hpp"

NB_MODULE(_engine, m) {
  m.doc() = "rcmbench's step engine (C++17: Eigen, pinocchio, daqp), see cpp/include/rcmbench";
  bind_records(m);
  bind_parts(m);
  bind_stepper(m);
}
