#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "poseservo/core/sincos.hpp"

namespace poseservo {
namespace {

// Distance in units in the last place between two doubles of the same sign (or both near 0).
std::int64_t ulpDistance(double a, double b) {
  if (a == b) return 0;
  std::int64_t ia, ib;
  std::memcpy(&ia, &a, sizeof a);
  std::memcpy(&ib, &b, sizeof b);
  if (ia < 0) ia = std::numeric_limits<std::int64_t>::min() - ia;  // a monotone integer order
  if (ib < 0) ib = std::numeric_limits<std::int64_t>::min() - ib;
  return ia > ib ? ia - ib : ib - ia;
}

TEST(SinCos, AgreesWithTheLibraryOnJointAnglesAndBeyond) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-50.0, 50.0);
  std::int64_t worst = 0, exact = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    const double x = angle(rng);
    double s, c;
    sinCos(x, s, c);
    ASSERT_LE(ulpDistance(s, std::sin(x)), 2) << "x = " << x << ": " << s << " against " << std::sin(x);
    ASSERT_LE(ulpDistance(c, std::cos(x)), 2) << "x = " << x << ": " << c << " against " << std::cos(x);
    worst = std::max({worst, ulpDistance(s, std::sin(x)), ulpDistance(c, std::cos(x))});
    exact += (s == std::sin(x)) + (c == std::cos(x));
  }
  EXPECT_LE(worst, 2);
  EXPECT_GT(exact, 0.75 * 2 * 200000);  // mostly the library's value itself (81 % when written)
}

TEST(SinCos, QuadrantBoundariesZerosAndTinyAngles) {
  for (int k = -40; k <= 40; ++k)
    for (const double offset : {-1e-9, -1e-15, 0.0, 1e-15, 1e-9}) {
      const double x = k * 0.7853981633974483 + offset;  // multiples of pi/4, either side
      double s, c;
      sinCos(x, s, c);
      EXPECT_NEAR(s, std::sin(x), 4e-16) << "x = " << x;
      EXPECT_NEAR(c, std::cos(x), 4e-16) << "x = " << x;
    }
  for (const double x : {0.0, -0.0, 1e-300, -1e-20, 1e-8}) {
    double s, c;
    sinCos(x, s, c);
    EXPECT_EQ(s, std::sin(x)) << "x = " << x;
    EXPECT_EQ(c, std::cos(x)) << "x = " << x;
    EXPECT_EQ(std::signbit(s), std::signbit(x)) << "x = " << x;
  }
}

TEST(SinCos, LargeAndNonFiniteAnglesAreTheLibrarysOwn) {
  for (const double x : {1e5 + 1.0, -3e7, 1e300}) {
    double s, c;
    sinCos(x, s, c);
    EXPECT_EQ(s, std::sin(x)) << "x = " << x;
    EXPECT_EQ(c, std::cos(x)) << "x = " << x;
  }
  for (const double x : {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    double s, c;
    sinCos(x, s, c);
    EXPECT_TRUE(std::isnan(s) && std::isnan(c)) << "x = " << x;
  }
  float fs, fc;
  sinCos(0.5f, fs, fc);  // other scalar types: the library's functions
  EXPECT_EQ(fs, std::sin(0.5f));
  EXPECT_EQ(fc, std::cos(0.5f));
}

}  // namespace
}  // namespace poseservo
