// The interface every controller law implements (SPEC section 6): from one step's problem (the task,
// the RCM rows, the box) to u_dot, with a status. Rows of J_t in (px, px, mm, deg)/s per unit u_dot,
// of J_rcm in m/s (an inequality model: its rows' units). A Python plug-in subclasses Law.
#pragma once

#include <memory>
#include <string>

#include "rcmbench/registry.hpp"
#include "rcmbench/types.hpp"

namespace rcmbench {

struct Problem {
  Mat J_t;       // N_f x N_u
  Mat J_rcm;     // N_rcm x N_u
  Vec sdot;      // s_dot_des = -K_s (s - s*)
  Vec v_rcm;     // v_rcm,des (an inequality model: the rows' upper bounds)
  Vec lb, ub;    // the box on u_dot
  Vec W_u, W_s, W_rcm;  // diagonal weights
  Mat J_s;       // N_f x 6: camera twist -> s_dot (the IK law's)
  Mat bJ;        // 6 x nq: body Jacobian of {b}
  double L_rod = 0.0;   // [m]
  double lambda = 0.0;  // the RCM model's lambda
  Vec u_pref;    // a posture task's preferred velocity (zeros: none)
  bool rcm_inequality = false;  // the RCM rows are J_rcm u_dot <= v_rcm
};

enum class SolveStatus { ok, fallback, failed };

struct LawResult {
  Vec u_dot;
  SolveStatus status = SolveStatus::ok;  // fallback: a documented fallback gave u_dot; failed: u_dot = 0
  std::string note;                      // what went wrong (empty when ok)
};

class Law {
 public:
  virtual ~Law() = default;
  virtual LawResult solve(const Problem& p) const = 0;
};

// The bundled laws by their controller names (pi1, pi2, qp1, qp2, qp3, ik)
const Registry<Law>& laws();

}  // namespace rcmbench
