#pragma once
// Runs code that must throw poseservo::InputError and hands back the message for inspection.

#include <string>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"

namespace poseservo::test {

/// Runs `body`, expects an InputError and returns its message ("" and a test failure otherwise).
template <class Body>
std::string inputErrorOf(Body&& body) {
  try {
    body();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return {};
}

}  // namespace poseservo::test
