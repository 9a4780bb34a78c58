#include "rcmbench/rcm_models.hpp"

namespace rcmbench {

template <class Model>
static std::unique_ptr<RcmModel> make(const RcmOptions& o) {
  return std::make_unique<Model>(o);
}

const Registry<RcmModel, RcmOptions>& rcm_models() {
  static const Registry<RcmModel, RcmOptions> r("RCM model", {{"rcm1", make<TangentPlane>},
                                                              {"rcm2", make<ShaftProjection>},
                                                              {"rcm3", make<VirtualJoint>},
                                                              {"vfi", make<VectorFieldInequality>},
                                                              {"none", make<FreeCamera>}});
  return r;
}

}  // namespace rcmbench
