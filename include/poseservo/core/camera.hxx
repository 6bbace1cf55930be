#pragma once
// Template bodies of PinholeCamera. Included by camera.hpp.

#include <cmath>

#include "poseservo/core/error.hpp"

namespace poseservo {

template <class S>
PinholeCamera<S>::PinholeCamera(const CameraIntrinsics& in) : intrinsics_(in) {
  require(in.width > 0 && in.height > 0, "camera: width and height must be > 0, got ", in.width,
          "x", in.height);
  require(std::isfinite(in.fx) && in.fx > 0, "camera: fx must be finite and > 0, got ", in.fx);
  require(std::isfinite(in.fy) && in.fy > 0, "camera: fy must be finite and > 0, got ", in.fy);
  require(std::isfinite(in.cx), "camera: cx must be finite, got ", in.cx);
  require(std::isfinite(in.cy), "camera: cy must be finite, got ", in.cy);
  const char* names[5] = {"k1", "k2", "p1", "p2", "k3"};
  has_distortion_ = false;
  for (int i = 0; i < 5; ++i) {
    require(std::isfinite(in.distortion[i]), "camera: distortion ", names[i],
            " must be finite, got ", in.distortion[i]);
    has_distortion_ = has_distortion_ || in.distortion[i] != 0.0;
  }
  fx_ = S(in.fx);
  fy_ = S(in.fy);
  cx_ = S(in.cx);
  cy_ = S(in.cy);
  k1_ = S(in.distortion[0]);
  k2_ = S(in.distortion[1]);
  p1_ = S(in.distortion[2]);
  p2_ = S(in.distortion[3]);
  k3_ = S(in.distortion[4]);
}

template <class S>
PinholeCamera<S> PinholeCamera<S>::fromK(const Matrix3& K, int width, int height,
                                         const std::array<double, 5>& distortion) {
  require(K(0, 1) == S(0) && K(1, 0) == S(0) && K(2, 0) == S(0) && K(2, 1) == S(0) && K(2, 2) == S(1),
          "camera: K must be [fx 0 cx; 0 fy cy; 0 0 1] (no skew), got\n", K);
  CameraIntrinsics in;
  in.width = width;
  in.height = height;
  in.fx = double(K(0, 0));
  in.fy = double(K(1, 1));
  in.cx = double(K(0, 2));
  in.cy = double(K(1, 2));
  in.distortion = distortion;
  return PinholeCamera(in);
}

template <class S>
typename PinholeCamera<S>::Vector2 PinholeCamera<S>::distort(const Vector2& n, Matrix2* J) const {
  if (!has_distortion_) {
    if (J) J->setIdentity();
    return n;
  }
  const S x = n.x(), y = n.y();
  const S r2 = x * x + y * y;
  const S radial = S(1) + r2 * (k1_ + r2 * (k2_ + r2 * k3_));
  const Vector2 d(x * radial + S(2) * p1_ * x * y + p2_ * (r2 + S(2) * x * x),
                  y * radial + p1_ * (r2 + S(2) * y * y) + S(2) * p2_ * x * y);
  if (J) {
    // d(radial)/d(r2), then chain through d(r2)/dx = 2x.
    const S dradial = k1_ + r2 * (S(2) * k2_ + S(3) * k3_ * r2);
    const S drx = S(2) * x * dradial, dry = S(2) * y * dradial;
    (*J)(0, 0) = radial + x * drx + S(2) * p1_ * y + S(6) * p2_ * x;
    (*J)(0, 1) = x * dry + S(2) * p1_ * x + S(2) * p2_ * y;
    (*J)(1, 0) = y * drx + S(2) * p1_ * x + S(2) * p2_ * y;
    (*J)(1, 1) = radial + y * dry + S(6) * p1_ * y + S(2) * p2_ * x;
  }
  return d;
}

template <class S>
typename PinholeCamera<S>::Vector2 PinholeCamera<S>::undistort(const Vector2& d) const {
  if (!has_distortion_) return d;
  Vector2 n = d;
  Matrix2 J;
  for (int iteration = 0; iteration < 20; ++iteration) {
    const Vector2 residual = distort(n, &J) - d;
    if (residual.squaredNorm() < S(1e-28)) break;
    const S det = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
    if (det == S(0)) break;  // degenerate lens model far outside its valid range
    n -= Vector2(J(1, 1) * residual.x() - J(0, 1) * residual.y(),
                 -J(1, 0) * residual.x() + J(0, 0) * residual.y()) / det;
  }
  return n;
}

template <class S>
typename PinholeCamera<S>::Vector2 PinholeCamera<S>::project(const Vector3& p) const {
  const Vector2 d = distort(Vector2(p.x() / p.z(), p.y() / p.z()));
  return Vector2(fx_ * d.x() + cx_, fy_ * d.y() + cy_);
}

template <class S>
typename PinholeCamera<S>::Vector2 PinholeCamera<S>::project(const Vector3& p, Matrix23* J) const {
  const S inv_z = S(1) / p.z();
  const Vector2 n(p.x() * inv_z, p.y() * inv_z);
  Matrix2 Jd;
  const Vector2 d = distort(n, &Jd);
  if (J) {
    Matrix23 Jn;
    Jn << inv_z, S(0), -n.x() * inv_z, S(0), inv_z, -n.y() * inv_z;
    *J = Jd * Jn;
    J->row(0) *= fx_;
    J->row(1) *= fy_;
  }
  return Vector2(fx_ * d.x() + cx_, fy_ * d.y() + cy_);
}

template <class S>
bool PinholeCamera<S>::tryProject(const Vector3& p, Vector2& pixel, S min_depth) const {
  if (!(p.z() > min_depth)) return false;
  pixel = project(p);
  return true;
}

template <class S>
typename PinholeCamera<S>::Vector2 PinholeCamera<S>::normalizedRay(const Vector2& pixel) const {
  return undistort(Vector2((pixel.x() - cx_) / fx_, (pixel.y() - cy_) / fy_));
}

template <class S>
typename PinholeCamera<S>::Vector3 PinholeCamera<S>::unproject(const Vector2& pixel, S depth) const {
  const Vector2 n = normalizedRay(pixel);
  return Vector3(n.x() * depth, n.y() * depth, depth);
}

template <class S>
bool PinholeCamera<S>::isInImage(const Vector2& px, S margin) const {
  // Pixel centres run from 0 to width-1; a pixel covers [-0.5, width - 0.5).
  return px.x() >= -S(0.5) + margin && px.y() >= -S(0.5) + margin &&
         px.x() < S(intrinsics_.width) - S(0.5) - margin &&
         px.y() < S(intrinsics_.height) - S(0.5) - margin;
}

template <class S>
void PinholeCamera<S>::checkImageSize(int width, int height, const std::string& what) const {
  if (width != intrinsics_.width || height != intrinsics_.height) {
    throw InvalidArgument(detail::concat(what, " is ", width, "x", height, " but the camera is ",
                                         intrinsics_.width, "x", intrinsics_.height));
  }
}

template <class S>
PinholeCamera<S> PinholeCamera<S>::scaled(S factor) const {
  require(factor > S(0), "camera: scale factor must be > 0, got ", factor);
  CameraIntrinsics in = intrinsics_;
  const double f = double(factor);
  in.width = static_cast<int>(std::lround(intrinsics_.width * f));
  in.height = static_cast<int>(std::lround(intrinsics_.height * f));
  in.fx *= f;
  in.fy *= f;
  in.cx = (intrinsics_.cx + 0.5) * f - 0.5;
  in.cy = (intrinsics_.cy + 0.5) * f - 0.5;
  return PinholeCamera(in);
}

template <class S>
typename PinholeCamera<S>::Matrix3 PinholeCamera<S>::K() const {
  Matrix3 K;
  K << fx_, S(0), cx_, S(0), fy_, cy_, S(0), S(0), S(1);
  return K;
}

}  // namespace poseservo
