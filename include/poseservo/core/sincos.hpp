#pragma once
/// sin and cos of one angle together, inline: what a joint transform needs once per joint.
/// A call into libm's sincos was a quarter of CRBA's time on the Panda, and calls cannot overlap
/// the way seven independent inline evaluations do.
///
/// Method (double): x = k pi/2 + r with |r| <= pi/4, k = round(x 2/pi), by Cody-Waite reduction
/// with pi/2 in three parts, the first two of 30 significant bits so that k times each is exact
/// for |k| < 2^23. sin r and cos r from their Taylor series to r^17 and r^18 (the first omitted
/// terms are below 1e-19 on |r| <= pi/4; Estrin's scheme), then the quadrant k mod 4. Agrees with std::sin
/// and std::cos to 2 ulp (tests/core/test_sincos.cpp). For |x| > 1e5, infinities and NaN, and for scalar
/// types other than double it returns std::sin and std::cos.

#include <cmath>

namespace poseservo {

template <class S>
inline void sinCos(S x, S& s, S& c) {
  using std::cos, std::sin;
  s = sin(x);
  c = cos(x);
}

inline void sinCos(double x, double& s, double& c) {
  if (!(std::abs(x) <= 1e5)) {  // also NaN
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  if (x == 0.0) {  // keeps the sign of -0, which the series would lose
    s = x;
    c = 1.0;
    return;
  }
  constexpr double two_over_pi = 0.6366197723675814;
  constexpr double pio2_a = 1.570796325802803;      // pi/2 to 30 bits
  constexpr double pio2_b = 9.920935791635221e-10;  // the next 30 bits
  constexpr double pio2_c = 5.170182981794105e-19;  // the rest
  // Round to nearest by adding and subtracting 1.5 * 2^52 (nearbyint is a libm call without
  // SSE4.1); exact for |x 2/pi| < 2^51.
  constexpr double round_shift = 6755399441055744.0;
  const double k = (x * two_over_pi + round_shift) - round_shift;
  const double r = ((x - k * pio2_a) - k * pio2_b) - k * pio2_c;
  const double r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;
  // The polynomials in r^2 with the coefficients (-1)^n / (2n+1)! and (-1)^n / (2n)!, by Estrin's
  // scheme: half the dependent multiply-adds of Horner's (the latency is what counts here).
  const double sin_p = (-0.16666666666666666 + r2 * 0.008333333333333333) +
                       r4 * (-0.0001984126984126984 + r2 * 2.7557319223985893e-06) +
                       r8 * ((-2.505210838544172e-08 + r2 * 1.6059043836821613e-10) +
                             r4 * (-7.647163731819816e-13 + r2 * 2.8114572543455206e-15));
  const double cos_p =
      (-0.5 + r2 * 0.041666666666666664) + r4 * (-0.001388888888888889 + r2 * 2.48015873015873e-05) +
      r8 * ((-2.755731922398589e-07 + r2 * 2.08767569878681e-09) +
            r4 * (-1.1470745597729725e-11 + r2 * 4.779477332387385e-14) - r8 * 1.5619206968586225e-16);
  const double sin_r = r + r * r2 * sin_p;
  const double cos_r = 1.0 + r2 * cos_p;
  switch (static_cast<long>(k) & 3) {
    case 0:
      s = sin_r;
      c = cos_r;
      break;
    case 1:
      s = cos_r;
      c = -sin_r;
      break;
    case 2:
      s = -sin_r;
      c = -cos_r;
      break;
    default:
      s = -cos_r;
      c = sin_r;
      break;
  }
}

}  // namespace poseservo
