// The target's analytic paths, p_tar(t) [m] in {s} at t [s]; a path evaluated by Python (waypoints)
// is given to the step instead.
#pragma once

#include "rcmbench/types.hpp"

namespace rcmbench {

enum class PathKind { python = -1, stationary = 0, line = 1, helix = 2, figure_eight = 3 };

// params: stationary [c]; line [p1, pK, T]; helix [c, r, w, phi, rise, T]; figure eight [c, a, b, w]
struct PathSpec {
  PathKind kind = PathKind::python;
  Vec params;
};

Vec3 path_position(const PathSpec& path, double t);

}  // namespace rcmbench
