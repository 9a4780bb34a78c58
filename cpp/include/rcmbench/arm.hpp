// The arm: pinocchio's model rebuilt from the Python model's joints (revolute and prismatic, aligned or
// not), with the connector frame {b}; one forward-kinematics pass gives {b}'s pose and LOCAL Jacobian.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rcmbench/types.hpp"

namespace rcmbench {

// One joint as pinocchio's Python model describes it: its kind (pinocchio's shortname, e.g.
// "JointModelRZ", "JointModelRevoluteUnaligned", "JointModelPX"), its axis (unaligned kinds), its
// parent joint (0: the world) and its placement in the parent (4x4).
struct JointSpec {
  std::string kind;
  Vec3 axis = Vec3::Zero();
  int parent = 0;
  Mat4 placement = Mat4::Identity();
};

struct ArmPose {
  Mat4 H;  // pose of {b} in {s}
  Mat J;   // LOCAL Jacobian of {b}, 6 x nq, rows [v; omega] (pinocchio's order)
};

class Arm {
 public:
  // frame_joint: the joint {b} is attached to; frame_placement: {b} in that joint's frame
  Arm(const std::vector<JointSpec>& joints, int frame_joint, const Mat4& frame_placement);
  ~Arm();
  Arm(Arm&&) noexcept;
  Arm(const Arm& other);  // a deep copy: its own pinocchio data
  int nq() const;
  // computeJointJacobians, updateFramePlacement({b}), getFrameJacobian(LOCAL) at q [rad or m]
  void kinematics(const Eigen::Ref<const Vec>& q, ArmPose& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rcmbench
