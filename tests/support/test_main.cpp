#include <gtest/gtest.h>

#include "poseservo/core/log.hpp"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  poseservo::log::setLevel(poseservo::log::Level::warn);
  return RUN_ALL_TESTS();
}
