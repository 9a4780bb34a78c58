// The only translation unit that includes pinocchio (its headers are the engine's heaviest).
#include "rcmbench/arm.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <stdexcept>

namespace rcmbench {

namespace pin = pinocchio;

// The joints an arm may have (revolute and prismatic, aligned with an axis of their frame or not):
// pinocchio's model over this collection instead of its default one (25 kinds, composite and mimic
// joints among them), which halves what the compiler instantiates and nothing else changes
template <typename Scalar_, int Options_>
struct ArmJoints {
  typedef Scalar_ Scalar;
  static constexpr int Options = Options_;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pin::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pin::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pin::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pin::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  typedef pin::JointModelCompositeTpl<Scalar, Options, ArmJoints> JointModelComposite;  // pinocchio's model
  typedef pin::JointModelMimicTpl<Scalar, Options, ArmJoints> JointModelMimic;  // code asks for these two
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned, JointModelPX, JointModelPY,
                         JointModelPZ, JointModelPrismaticUnaligned, boost::recursive_wrapper<JointModelComposite>,
                         boost::recursive_wrapper<JointModelMimic>>
      JointModelVariant;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pin::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pin::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pin::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pin::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef pin::JointDataCompositeTpl<Scalar, Options, ArmJoints> JointDataComposite;
  typedef pin::JointDataMimicTpl<Scalar, Options, ArmJoints> JointDataMimic;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned, JointDataPX, JointDataPY,
                         JointDataPZ, JointDataPrismaticUnaligned, boost::recursive_wrapper<JointDataComposite>,
                         boost::recursive_wrapper<JointDataMimic>>
      JointDataVariant;
};

using Model = pin::ModelTpl<double, 0, ArmJoints>;
using Data = pin::DataTpl<double, 0, ArmJoints>;
using JointModel = pin::JointModelTpl<double, 0, ArmJoints>;
using Frame = pin::FrameTpl<double, 0>;

struct Arm::Impl {
  Model model;
  mutable Data data;
  pin::FrameIndex fid = 0;
  mutable Eigen::Matrix<double, 6, Eigen::Dynamic> J;
};

static JointModel joint_model(const JointSpec& j) {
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
  impl_->fid = m.addFrame(Frame("scope_b", pin::JointIndex(frame_joint), se3(frame_placement), pin::OP_FRAME));
  impl_->data = Data(m);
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
