// The trace format (SPEC section 9): one row per step. Positions and errors in mm in {s} (ercm_r* in
// {rcm}), joint angles in rad (bending angles after the arm's), rates per second, features in their
// units, solve_us in microseconds.
#pragma once

#include <string>
#include <vector>

#include "rcmbench/types.hpp"

namespace rcmbench {

constexpr int TRACE_VERTICES = 4;  // the target rectangle's corners

// where each block of a row starts, for nt joint columns and nf features
struct TraceLayout {
  int nt = 0, nf = 0;
  int k, t, q, dq, lam, dlam, s, sd, pb, pe, pc, Rc, ptro, prcm, ercm, ercm_r, d_pivot, ptar, verts, img, visible,
      solver_ok, solve_us, sigma_min, width;
  TraceLayout(int nt, int nf);
};

std::vector<std::string> trace_columns(int nt, int nf);

// lambda_geo = (p_e - p_b)'(p - p_b) / |p_e - p_b|^2, and the distance from p to the segment b->e [m]
double shaft_lambda(const Vec3& p, const Vec3& p_b, const Vec3& p_e);
double segment_distance(const Vec3& p, const Vec3& p_b, const Vec3& p_e, double lam_geo);

}  // namespace rcmbench
