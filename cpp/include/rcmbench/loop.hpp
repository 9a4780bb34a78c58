// The run loop (SPEC section 2): each step the Stepper's control step, then the checks that end a run,
// in SPEC's order, then u_{k+1} = u_k + u_dot_k dt with t = (k - 1) dt. A run ends early, at the step
// that ends it (kept in the trace), when the shaft leaves the trocar (lambda_geo outside its bounds or
// d_pivot above its limit: rcm_lost), a target vertex is behind the camera, a part broke its interface
// (fault), the command or the features are not finite, the law failed even with its fallback
// (solver_breakdown), the target was out of view for max_lost_steps steps, or the run's wall-clock time
// passed its limit (checked between steps). A part that throws (a Python plug-in's exception) leaves
// the LoopState at the step that threw: its k is that step's number, its u that step's state.
#pragma once

#include <functional>

#include "rcmbench/step.hpp"

namespace rcmbench {

// what ends a run, and rcm_lost's bounds: lambda_geo in (lambda_lo, lambda_hi), d_pivot <= max_pivot [mm]
struct LoopLimits {
  int max_lost_steps = 1;
  double lambda_lo = 0.0, lambda_hi = 1.0;  // termination.min_outside, min_insertion as fractions of L_rod
  double max_pivot_mm = Inf;
  double wall_s = Inf;                      // termination.max_wall_s [s]
};

enum class StepEnd { none, rcm_lost, target_behind_camera, fault, non_finite, solver_breakdown, target_lost,
                     wall_time_exceeded };

// where a run stands: the next step's state, and what the last step left
struct LoopState {
  Vec u;                 // the decision vector
  Vec s_prev;            // the last step's features (NaN before the first)
  long k = 0;            // steps taken (the next is step k + 1, at t = k dt); while a step runs, its number
  int lost = 0;          // consecutive steps with the target out of view
  int fallback_steps = 0;
  double step_us = NaN;  // the last step's wall time [us] (NaN for a step that ended before its command)
};

// One step of the loop at st into row (the trace's width; NaN-filled by the caller): the step's end,
// none while the run goes on (st then holds the next step's state).
StepEnd advance(Stepper& stepper, LoopState& st, const Vec3& p_tar, const Mat& noise, double* row,
                const LoopLimits& limits);

// The buffers of a whole run of n steps: trace (n x width), sigma_max and step_us (n); noise
// (n * vertices x 2, empty: none) and p_tar (n x 3, a path evaluated by the caller; empty: the plan's)
struct RunBuffers {
  long n_steps = 0;
  const Mat* noise = nullptr;
  const Mat* p_tar = nullptr;
  double* trace = nullptr;
  double* sigma_max = nullptr;
  double* step_us = nullptr;
};

// Steps from st until the run ends or n_steps are taken (completed: StepEnd::none); progress(k, n) after
// each step that gave a command, when set.
StepEnd run(Stepper& stepper, LoopState& st, const RunBuffers& buffers, const LoopLimits& limits,
            const std::function<void(long, long)>& progress);

}  // namespace rcmbench
