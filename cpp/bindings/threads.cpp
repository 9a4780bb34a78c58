// Interrupting a run from another thread, and ending a process whose run never returns:
// - raise_in_thread: Python's PyThreadState_SetAsyncExc (its public C API), for the wall-clock watchdog
//   of a run off the main thread (rcmbench.sim.wall_clock), where no signal reaches;
// - exit_after: a native thread (it needs no GIL, which code that never returns may hold) that ends the
//   process with exit code 1 and a message at a deadline, unless cancelled first (rcmbench run's bound).
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <nanobind/stl/string.h>

#include "bindings.hpp"

namespace {

struct Deadline {
  std::mutex mutex;
  std::condition_variable cv;
  bool cancelled = false;
};

// the handle Python keeps: cancel() before the deadline, and the process goes on
struct ExitTimer {
  std::shared_ptr<Deadline> state;
  void cancel() {
    {
      std::lock_guard<std::mutex> lock(state->mutex);
      state->cancelled = true;
    }
    state->cv.notify_all();
  }
};

}  // namespace

void bind_threads(nb::module_& m) {
  m.def(
      "raise_in_thread",
      [](unsigned long thread_id, nb::handle exc_type) {
        // no clearing (a NULL exception): on CPython 3.11 that leaves the eval breaker set for good
        // when the thread holds none (rcmbench.sim.wall_clock.WallClock.stop)
        if (!PyExceptionClass_Check(exc_type.ptr()))
          throw nb::type_error("raise_in_thread: exc_type must be an exception class");
        return PyThreadState_SetAsyncExc(thread_id, exc_type.ptr());
      },
      nb::arg("thread_id"), nb::arg("exc_type"),
      "exc_type raised in the thread thread_id (threading.get_ident()) the next time it runs Python code. "
      "Returns how many threads it was set in (0: no such thread).");
  nb::class_<ExitTimer>(m, "ExitTimer", "exit_after's deadline: cancel() it and the process goes on")
      .def("cancel", &ExitTimer::cancel);
  m.def(
      "exit_after",
      [](double seconds, std::string message) {
        if (!(seconds >= 0.0)) throw nb::value_error("exit_after: seconds must be >= 0");
        ExitTimer timer{std::make_shared<Deadline>()};
        std::thread([state = timer.state, seconds, message = std::move(message)] {
          std::unique_lock<std::mutex> lock(state->mutex);
          if (state->cv.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return state->cancelled; }))
            return;
          std::fputs(message.c_str(), stderr);
          std::fflush(stderr);
          std::_Exit(1);
        }).detach();
        return timer;
      },
      nb::arg("seconds"), nb::arg("message"),
      "In seconds, unless cancelled: message on stderr and the process ends with exit code 1, whatever "
      "its threads are doing (no GIL needed, no clean-up run).");
}
