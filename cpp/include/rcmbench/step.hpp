// One control step (SPEC section 2): the arm's kinematics (pinocchio), the scope's frames (a flexible
// scope's bending section on top), the RCM model's terms, the target's path, the camera's view, the
// features, the latency line, the box on u_dot, the posture task, the law, and the trace row. The
// parts are the three interfaces (RcmModel, FeatureSet, Law); this is the one orchestration.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "rcmbench/arm.hpp"
#include "rcmbench/camera.hpp"
#include "rcmbench/feature_set.hpp"
#include "rcmbench/law.hpp"
#include "rcmbench/path.hpp"
#include "rcmbench/rcm_model.hpp"
#include "rcmbench/scope.hpp"
#include "rcmbench/trace.hpp"

namespace rcmbench {

// Everything constant over a run (SI; features in their units)
struct Plan {
  int nq = 0, nb = 0, nx = 0;   // arm joints, bending angles, the model's extra variables
  double L_rod = 0.0;           // [m]
  double L_bend = 0.0;          // [m] a flexible scope's bending section (nb = 2)
  double dt = 0.0;              // [s]
  double step_time = Inf;       // [s] when s* changes to s_step
  double posture_gain = 0.0;    // K_p [1/s]
  Intrinsics camera;            // the true camera (the view)
  Mat corners;                  // (4, 3) the target's corners about its centre [m]
  Vec u_min, u_max, udot_max;   // over u = [joints, bending, extra]
  Vec K_s, W_u, W_s, W_rcm;
  Vec3 p_tro = Vec3::Zero();       // the trocar as the controller believes it [m]
  Vec3 p_tro_true = Vec3::Zero();  // the true trocar [m]
  PathSpec path;
  Vec s_star, s_step;
  Vec q_mid;                    // the posture task's mid-range posture
  int latency = 0;              // steps of feature latency
  std::vector<int> active;      // the decision variables the law moves (locked bending left out)
};

// The step's corrections of an inequality model's command (Stepper::correct): the passes aim this fraction of
// the linearisation's error inside the floor, and a command still short is halved at most this many times
constexpr double CORRECTION_MARGIN = 0.01;
constexpr int CORRECTION_BACKTRACKS = 10;

// What a step leaves: every intermediate the caller may look at, and how it went
struct StepResult {
  ScopeState scope;
  RcmTerms terms;
  Vec3 p_tar = Vec3::Zero();
  Mat verts, Xc, uv, uv_meas;
  Vec s, s_des;
  Mat J_s, J_t;
  Vec lb, ub, sdot, u_pref, u_dot;
  bool behind = false, visible = false, finite = true;
  SolveStatus status = SolveStatus::ok;
  std::string note;
  double sigma_max = NaN, lam_geo = NaN, solve_us = 0.0;
  int corrections = 0;  // the law solved again for an inequality model's margins (RcmModel::corrections)
  std::string fault;  // a part broke its interface (wrong shape): which and how; the step stopped there
  // phase stamps [ns since the step began]: kinematics, RCM, features, law
  double phase_ns[4] = {0, 0, 0, 0};
};

class Stepper {
 public:
  Stepper(Arm arm, Plan plan, std::shared_ptr<const RcmModel> rcm, std::shared_ptr<const FeatureSet> features,
          std::shared_ptr<const Law> law);

  // One step at state u, time t [s]. p_tar: the target's position when Python evaluates its path
  // (else ignored); noise (n, 2) [px] added to the pixels; s_prev the last step's features (NaN: none).
  // With a row (trace_layout().width doubles), step number k >= 1 is written into it.
  const StepResult& step(const Vec& u, double t, const Vec3& p_tar, const Mat& noise, const Vec& s_prev, double* row,
                         long k);
  void reset();  // empty the latency line
  const Plan& plan() const { return plan_; }
  const StepResult& last() const { return r_; }  // the last step's record (until the next step)
  const TraceLayout& trace_layout() const { return layout_; }
  int n_u() const { return plan_.nq + plan_.nb + plan_.nx; }
  int n_rcm() const { return rcm_->rows(); }
  int n_features() const { return features_->size(); }
  const RcmModel& rcm() const { return *rcm_; }
  const FeatureSet& features() const { return *features_; }
  const Law& law() const { return *law_; }

 private:
  void record_pose(double* row, long k, double t, const Vec& u);
  void record_command(double* row, const Vec& sv);  // sv: singular values of [J_t; J_rcm]
  std::pair<Vec, Mat> delayed(const Vec& s, const Mat& J_s);
  void correct(const Vec& u);
  void take(LawResult&& lr);

  Arm arm_;
  Plan plan_;
  std::shared_ptr<const RcmModel> rcm_;
  std::shared_ptr<const FeatureSet> features_;
  std::shared_ptr<const Law> law_;
  TraceLayout layout_;
  ArmPose pose_;
  ArmPose next_pose_;      // the arm one step on (correct)
  ScopeState next_scope_;
  StepResult r_;
  Problem problem_;  // the law's problem, reused step to step
  Mat stacked_;      // [J_t; J_rcm], for the singular values
  std::vector<std::pair<Vec, Mat>> line_;  // the latency line's entries
  int kept_ = 0, slot_ = 0;
};

}  // namespace rcmbench
