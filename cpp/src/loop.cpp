#include "rcmbench/loop.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>

namespace rcmbench {

namespace {
using Clock = std::chrono::steady_clock;

bool rcm_lost(const StepResult& r, const double* row, int d_pivot, const LoopLimits& lim) {
  const double lam = r.lam_geo;
  if (!std::isfinite(lam)) return false;  // a non-finite pose: the non_finite check ends the run
  return lam <= 0.0 || lam >= 1.0 || lam <= lim.lambda_lo || lam >= lim.lambda_hi || row[d_pivot] > lim.max_pivot_mm;
}
}  // namespace

StepEnd advance(Stepper& stepper, LoopState& st, const Vec3& p_tar, const Mat& noise, double* row,
                const LoopLimits& lim) {
  const Plan& p = stepper.plan();
  const TraceLayout& L = stepper.trace_layout();
  const auto t0 = Clock::now();
  const double t = double(st.k) * p.dt;
  st.k += 1;  // this step's number, while it runs
  st.step_us = NaN;
  const StepResult& r = stepper.step(st.u, t, p_tar, noise, st.s_prev, row, st.k);
  if (!r.fault.empty()) return StepEnd::fault;
  if (rcm_lost(r, row, L.d_pivot, lim)) return StepEnd::rcm_lost;
  if (r.behind) {
    row[L.visible] = 0.0;
    return StepEnd::target_behind_camera;
  }
  st.step_us = double(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count()) * 1e-3;
  if (r.status == SolveStatus::fallback) st.fallback_steps += 1;
  if (!r.finite) return StepEnd::non_finite;
  if (r.status == SolveStatus::failed) return StepEnd::solver_breakdown;
  st.lost = r.visible ? 0 : st.lost + 1;
  if (st.lost >= lim.max_lost_steps) return StepEnd::target_lost;
  st.u += r.u_dot * p.dt;
  st.s_prev = r.s;
  return StepEnd::none;
}

StepEnd run(Stepper& stepper, LoopState& st, const RunBuffers& b, const LoopLimits& lim,
            const std::function<void(long, long)>& progress) {
  const TraceLayout& L = stepper.trace_layout();
  const long n = b.n_steps;
  const int nv = TRACE_VERTICES;
  if (b.noise && b.noise->size() && (b.noise->rows() != n * nv || b.noise->cols() != 2))
    throw std::invalid_argument("engine: the run's noise is not (n_steps * 4, 2)");
  if (b.p_tar && b.p_tar->size() && (b.p_tar->rows() != n || b.p_tar->cols() != 3))
    throw std::invalid_argument("engine: the run's target positions are not (n_steps, 3)");
  const Mat none(0, 2);
  const auto start = Clock::now();
  Mat noise_k(nv, 2);
  while (st.k < n) {
    const long i = st.k;
    const Mat* noise = &none;
    if (b.noise && b.noise->size()) {
      noise_k = b.noise->middleRows(i * nv, nv);
      noise = &noise_k;
    }
    const Vec3 p_tar = b.p_tar && b.p_tar->size() ? Vec3(b.p_tar->row(i).transpose()) : Vec3::Zero();
    const StepEnd end = advance(stepper, st, p_tar, *noise, b.trace + i * L.width, lim);
    b.sigma_max[i] = stepper.last().sigma_max;
    b.step_us[i] = st.step_us;
    const bool early = end == StepEnd::fault || end == StepEnd::rcm_lost || end == StepEnd::target_behind_camera;
    if (!early && progress) progress(st.k, n);
    if (end != StepEnd::none) return end;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (elapsed > lim.wall_s && st.k < n) return StepEnd::wall_time_exceeded;
  }
  return StepEnd::none;
}

}  // namespace rcmbench
