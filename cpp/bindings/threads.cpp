// Interrupting a run on another thread: Python's PyThreadState_SetAsyncExc (its public C API), for the
// wall-clock watchdog of a run off the main thread (rcmbench.sim.wall_clock), where no signal reaches.
#include "bindings.hpp"

void bind_threads(nb::module_& m) {
  m.def(
      "raise_in_thread",
      [](unsigned long thread_id, nb::handle exc_type) {
        if (!exc_type.is_none() && !PyExceptionClass_Check(exc_type.ptr()))
          throw nb::type_error("raise_in_thread: exc_type must be an exception class or None");
        return PyThreadState_SetAsyncExc(thread_id, exc_type.is_none() ? nullptr : exc_type.ptr());
      },
      nb::arg("thread_id"), nb::arg("exc_type").none(),
      "exc_type raised in the thread thread_id (threading.get_ident()) the next time it runs Python code; "
      "None clears one not yet raised. Returns how many threads it was set in (0: no such thread).");
}
