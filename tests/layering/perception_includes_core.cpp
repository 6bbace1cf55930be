// Compiles in the perception layer: core is below it.
#include "poseservo/core/error.hpp"
int main() { return poseservo::InvalidArgument("ok").what()[0] == 'o' ? 0 : 1; }
