// Explicit instantiations of the Lie groups, so that users do not compile them again.
#include "poseservo/core/se3.hpp"

namespace poseservo {
template class SO3<double>;
template class SO3<float>;
template class SE3<double>;
template class SE3<float>;
}  // namespace poseservo
