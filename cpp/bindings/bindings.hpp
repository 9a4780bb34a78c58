// The nanobind module rcmbench._engine, one part per file: records, parts (with trampolines for
// Python subclasses), the arm, the stepper, and interrupting another thread.
#pragma once

#include <nanobind/nanobind.h>

namespace nb = nanobind;

void bind_records(nb::module_& m);
void bind_parts(nb::module_& m);
void bind_stepper(nb::module_& m);
void bind_threads(nb::module_& m);
