// Must not compile in the perception layer: perception and control never include each other.
#include "poseservo/control/servo.hpp"
int main() { return 0; }
