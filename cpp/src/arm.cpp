// The only translation unit that includes pinocchio (its headers are the engine's heaviest).
#include "rcmbench/arm.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <stdexcept>

namespace rcmbench {

namespace pin = pinocchio;

struct Arm::Impl {
  pin::Model model;
  mutable pin::Data data;
  pin::FrameIndex fid = 0;
  mutable Eigen::Matrix<double, 6, Eigen::Dynamic> J;
};

static pin::JointModel joint_model(const JointSpec& j) {
  const std::string& k = j.kind;
  if (k == "JointModelRX") return pin::JointModelRX();
  if (k == "JointModelRY") return pin::JointModelRY();
  if (k == "JointModelRZ") return pin::JointModelRZ();
  if (k == "JointModelRevoluteUnaligned") return pin::JointModelRevoluteUnaligned(j.axis);
  if (k == "JointModelPX") return pin::JointModelPX();
  if (k == "JointModelPY") return pin::JointModelPY();
  if (k == "JointModelPZ") return pin::JointModelPZ();
  if (k == "JointModelPrismaticUnaligned") return pin::JointModelPrismaticUnaligned(j.axis);
  throw std::invalid_argument("engine: joint kind '" + k +
                              "' is not supported; allowed: revolute or prismatic joints (aligned or not)");
}

static pin::SE3 se3(const Mat4& T) { return pin::SE3(Mat3(T.topLeftCorner<3, 3>()), Vec3(T.topRightCorner<3, 1>())); }

Arm::Arm(const std::vector<JointSpec>& joints, int frame_joint, const Mat4& frame_placement) : impl_(new Impl) {
  auto& m = impl_->model;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointSpec& j = joints[i];
    if (j.parent < 0 || std::size_t(j.parent) > i)
      throw std::invalid_argument("engine: joint " + std::to_string(i + 1) + "'s parent must come before it");
    m.addJoint(pin::JointIndex(j.parent), joint_model(j), se3(j.placement), "joint" + std::to_string(i + 1));
  }
  if (frame_joint < 0 || std::size_t(frame_joint) > joints.size())
    throw std::invalid_argument("engine: the connector frame's joint is not one of the arm's");
  impl_->fid = m.addFrame(pin::Frame("scope_b", pin::JointIndex(frame_joint), se3(frame_placement), pin::OP_FRAME));
  impl_->data = pin::Data(m);
  impl_->J.setZero(6, m.nv);
}

Arm::~Arm() = default;
Arm::Arm(Arm&&) noexcept = default;
Arm::Arm(const Arm& other) : impl_(new Impl(*other.impl_)) {}

int Arm::nq() const { return impl_->model.nq; }

void Arm::kinematics(const Eigen::Ref<const Vec>& q, ArmPose& out) const {
  auto& I = *impl_;
  pin::computeJointJacobians(I.model, I.data, q);
  const pin::SE3& M = pin::updateFramePlacement(I.model, I.data, I.fid);
  I.J.setZero();
  pin::getFrameJacobian(I.model, I.data, I.fid, pin::LOCAL, I.J);
  out.H = M.toHomogeneousMatrix();
  out.J = I.J;
}

}  // namespace rcmbench
