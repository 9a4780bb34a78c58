// The arm, the run's plan, the step's result and the stepper.
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/vector.h>

#include "bindings.hpp"
#include "rcmbench/loop.hpp"
#include "rcmbench/step.hpp"

using namespace rcmbench;

using Row = nb::ndarray<double, nb::numpy, nb::c_contig, nb::ndim<1>, nb::device::cpu>;
using Rows = nb::ndarray<double, nb::numpy, nb::c_contig, nb::ndim<2>, nb::device::cpu>;

namespace {
double* row_of(const Stepper& s, Row& row) {
  if (long(row.shape(0)) != s.trace_layout().width)
    throw std::invalid_argument("engine: the trace row does not have the run's columns");
  return row.data();
}
}  // namespace

void bind_stepper(nb::module_& m) {
  // the step's corrections (Stepper::correct), for their Python form (rcmbench.sim.corrections)
  m.attr("CORRECTION_MARGIN") = CORRECTION_MARGIN;
  m.attr("CORRECTION_BACKTRACKS") = CORRECTION_BACKTRACKS;
  nb::class_<JointSpec>(m, "JointSpec", "One joint: pinocchio's kind name, axis, parent joint, placement (4x4)")
      .def(nb::init<>())
      .def_rw("kind", &JointSpec::kind)
      .def_rw("axis", &JointSpec::axis)
      .def_rw("parent", &JointSpec::parent)
      .def_rw("placement", &JointSpec::placement);
  nb::class_<Arm>(m, "Arm", "The arm's pinocchio model and its connector frame {b}")
      .def(nb::init<const std::vector<JointSpec>&, int, const Mat4&>(), nb::arg("joints"), nb::arg("frame_joint"),
           nb::arg("frame_placement"))
      .def_prop_ro("nq", &Arm::nq)
      .def("kinematics", [](const Arm& a, const Vec& q) {
             ArmPose pose;
             a.kinematics(q, pose);
             return std::make_pair(Mat4(pose.H), Mat(pose.J));
           }, nb::arg("q"), "(H: pose of {b} in {s}, J: LOCAL Jacobian of {b}, rows [v; omega])");
  nb::class_<Intrinsics>(m, "Intrinsics")
      .def(nb::init<>())
      .def_rw("fx", &Intrinsics::fx)
      .def_rw("fy", &Intrinsics::fy)
      .def_rw("cx", &Intrinsics::cx)
      .def_rw("cy", &Intrinsics::cy)
      .def_rw("width", &Intrinsics::width)
      .def_rw("height", &Intrinsics::height);
  nb::enum_<PathKind>(m, "PathKind")
      .value("python", PathKind::python)
      .value("stationary", PathKind::stationary)
      .value("line", PathKind::line)
      .value("helix", PathKind::helix)
      .value("figure_eight", PathKind::figure_eight);
  nb::class_<PathSpec>(m, "PathSpec")
      .def(nb::init<>())
      .def_rw("kind", &PathSpec::kind)
      .def_rw("params", &PathSpec::params);
  m.def("path_position", &path_position, nb::arg("path"), nb::arg("t"), "p_tar(t) [m] of an analytic path");
  nb::class_<Plan>(m, "Plan", "Everything constant over a run (SI; features in their units)")
      .def(nb::init<>())
      .def_rw("nq", &Plan::nq)
      .def_rw("nb", &Plan::nb)
      .def_rw("nx", &Plan::nx)
      .def_rw("L_rod", &Plan::L_rod)
      .def_rw("L_bend", &Plan::L_bend)
      .def_rw("dt", &Plan::dt)
      .def_rw("step_time", &Plan::step_time)
      .def_rw("posture_gain", &Plan::posture_gain)
      .def_rw("camera", &Plan::camera)
      .def_rw("corners", &Plan::corners)
      .def_rw("u_min", &Plan::u_min)
      .def_rw("u_max", &Plan::u_max)
      .def_rw("udot_max", &Plan::udot_max)
      .def_rw("K_s", &Plan::K_s)
      .def_rw("W_u", &Plan::W_u)
      .def_rw("W_s", &Plan::W_s)
      .def_rw("W_rcm", &Plan::W_rcm)
      .def_rw("p_tro", &Plan::p_tro)
      .def_rw("p_tro_true", &Plan::p_tro_true)
      .def_rw("path", &Plan::path)
      .def_rw("s_star", &Plan::s_star)
      .def_rw("s_step", &Plan::s_step)
      .def_rw("q_mid", &Plan::q_mid)
      .def_rw("latency", &Plan::latency)
      .def_rw("active", &Plan::active);
  nb::class_<StepResult>(m, "StepResult", "One step's intermediates and outcome")
      .def_ro("scope", &StepResult::scope)
      .def_ro("terms", &StepResult::terms)
      .def_ro("p_tar", &StepResult::p_tar)
      .def_ro("verts", &StepResult::verts)
      .def_ro("Xc", &StepResult::Xc)
      .def_ro("uv", &StepResult::uv)
      .def_ro("uv_meas", &StepResult::uv_meas)
      .def_ro("s", &StepResult::s)
      .def_ro("s_des", &StepResult::s_des)
      .def_ro("J_s", &StepResult::J_s)
      .def_ro("J_t", &StepResult::J_t)
      .def_ro("lb", &StepResult::lb)
      .def_ro("ub", &StepResult::ub)
      .def_ro("sdot", &StepResult::sdot)
      .def_ro("u_pref", &StepResult::u_pref)
      .def_ro("u_dot", &StepResult::u_dot)
      .def_ro("behind", &StepResult::behind)
      .def_ro("visible", &StepResult::visible)
      .def_ro("finite", &StepResult::finite)
      .def_ro("status", &StepResult::status)
      .def_ro("note", &StepResult::note)
      .def_ro("sigma_max", &StepResult::sigma_max)
      .def_ro("lam_geo", &StepResult::lam_geo)
      .def_ro("solve_us", &StepResult::solve_us)
      .def_ro("corrections", &StepResult::corrections)
      .def_ro("fault", &StepResult::fault)
      .def_prop_ro("phase_ns", [](const StepResult& r) { return std::vector<double>(r.phase_ns, r.phase_ns + 4); });
  nb::class_<Stepper>(m, "Stepper", "One control step of a run: the arm, the plan and the three parts")
      .def("__init__",
           [](Stepper* s, const Arm& arm, const Plan& plan, std::shared_ptr<RcmModel> rcm,
              std::shared_ptr<FeatureSet> features, std::shared_ptr<Law> law) {
             new (s) Stepper(Arm(arm), plan, std::move(rcm), std::move(features), std::move(law));
           },
           nb::arg("arm"), nb::arg("plan"), nb::arg("rcm"), nb::arg("features"), nb::arg("law"))
      .def("step",
           [](Stepper& s, const Vec& u, double t, const Vec3& p_tar, const Mat& noise, const Vec& s_prev,
              std::optional<Row> row, long k) -> StepResult {  // a copy: the step's own record
             double* out = row ? row_of(s, *row) : nullptr;
             return s.step(u, t, p_tar, noise, s_prev, out, out ? k : 0);
           },
           nb::arg("u"), nb::arg("t"), nb::arg("p_tar"), nb::arg("noise"), nb::arg("s_prev"), nb::arg("row").none(),
           nb::arg("k"))
      .def("step_into",
           [](Stepper& s, const Vec& u, double t, const Vec3& p_tar, const Mat& noise, const Vec& s_prev, Row row,
              long k) { s.step(u, t, p_tar, noise, s_prev, row_of(s, row), k); },
           nb::arg("u"), nb::arg("t"), nb::arg("p_tar"), nb::arg("noise"), nb::arg("s_prev"), nb::arg("row"),
           nb::arg("k"), "step() into the trace row, its record kept in the stepper (last)")
      .def_prop_ro("last", [](const Stepper& s) { return StepResult(s.last()); }, "a copy of the last step's record")
      .def_prop_ro("phase_ns", [](const Stepper& s) {
             const double* ph = s.last().phase_ns;
             return std::make_tuple(ph[0], ph[1], ph[2], ph[3]);
           }, "the last step's phase stamps [ns from its start]: kinematics, RCM, features, law")
      .def("advance",
           [](Stepper& s, LoopState& st, const Vec3& p_tar, const Mat& noise, Row row, const LoopLimits& lim) {
             return advance(s, st, p_tar, noise, row_of(s, row), lim);
           },
           nb::arg("state"), nb::arg("p_tar"), nb::arg("noise"), nb::arg("row"), nb::arg("limits"),
           "one step of the loop at state into row (NaN-filled): how it ended the run, none while it goes on")
      .def("run",
           [](Stepper& s, LoopState& st, const Mat& noise, const Mat& p_tar, Rows trace, Row sigma_max, Row step_us,
              const LoopLimits& lim, std::function<void(long, long)> progress) {
             const long n = long(trace.shape(0));
             if (long(trace.shape(1)) != s.trace_layout().width || long(sigma_max.shape(0)) != n ||
                 long(step_us.shape(0)) != n)
               throw std::invalid_argument("engine: the run's buffers do not have n_steps rows of the run's columns");
             RunBuffers b{n, &noise, &p_tar, trace.data(), sigma_max.data(), step_us.data()};
             return run(s, st, b, lim, progress);
           },
           nb::arg("state"), nb::arg("noise"), nb::arg("p_tar"), nb::arg("trace"), nb::arg("sigma_max"),
           nb::arg("step_us"), nb::arg("limits"), nb::arg("progress").none(),
           "the loop from state until the run ends or trace's rows are taken: how it ended (none: completed)")
      .def("reset", &Stepper::reset)
      .def_prop_ro("n_u", &Stepper::n_u)
      .def_prop_ro("n_rcm", &Stepper::n_rcm)
      .def_prop_ro("n_features", &Stepper::n_features)
      .def_prop_ro("row_width", [](const Stepper& s) { return s.trace_layout().width; });
  m.def("trace_columns", &trace_columns, nb::arg("n_joints"), nb::arg("n_features"));
  nb::class_<LoopLimits>(m, "LoopLimits", "What ends a run: lost steps, lambda_geo's bounds, d_pivot [mm], wall time [s]")
      .def(nb::init<>())
      .def_rw("max_lost_steps", &LoopLimits::max_lost_steps)
      .def_rw("lambda_lo", &LoopLimits::lambda_lo)
      .def_rw("lambda_hi", &LoopLimits::lambda_hi)
      .def_rw("max_pivot_mm", &LoopLimits::max_pivot_mm)
      .def_rw("wall_s", &LoopLimits::wall_s);
  nb::class_<LoopState>(m, "LoopState", "Where a run stands: u, the last features, steps taken, lost steps")
      .def(nb::init<>())
      .def_rw("u", &LoopState::u)
      .def_rw("s_prev", &LoopState::s_prev)
      .def_rw("k", &LoopState::k)
      .def_rw("lost", &LoopState::lost)
      .def_rw("fallback_steps", &LoopState::fallback_steps)
      .def_ro("step_us", &LoopState::step_us);
  nb::enum_<StepEnd>(m, "StepEnd")
      .value("none", StepEnd::none)
      .value("rcm_lost", StepEnd::rcm_lost)
      .value("target_behind_camera", StepEnd::target_behind_camera)
      .value("fault", StepEnd::fault)
      .value("non_finite", StepEnd::non_finite)
      .value("solver_breakdown", StepEnd::solver_breakdown)
      .value("target_lost", StepEnd::target_lost)
      .value("wall_time_exceeded", StepEnd::wall_time_exceeded);
}
