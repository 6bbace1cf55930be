#pragma once
/// Spatial algebra (Featherstone), in the [linear; angular] ordering used throughout poseservo.
/// Motion m = [v; w], force f = [f; n], both 6-vectors expressed in some frame at its origin.
/// Transforms take X_AB (pose of B in A) and move vectors from B coordinates to A coordinates.

#include <Eigen/Core>

#include "poseservo/core/se3.hpp"

namespace poseservo::robot {

template <class S>
using Vector6 = Eigen::Matrix<S, 6, 1>;
template <class S>
using Matrix6 = Eigen::Matrix<S, 6, 6>;

/// m1 x m2 (motion cross product, the Lie bracket).
template <class S>
inline Vector6<S> crossMotion(const Vector6<S>& m1, const Vector6<S>& m2) {
  Vector6<S> r;
  const auto v1 = m1.template head<3>(), w1 = m1.template tail<3>();
  const auto v2 = m2.template head<3>(), w2 = m2.template tail<3>();
  r.template head<3>() = w1.cross(v2) + v1.cross(w2);
  r.template tail<3>() = w1.cross(w2);
  return r;
}

/// m x* f (force cross product, = -(m x)^T f).
template <class S>
inline Vector6<S> crossForce(const Vector6<S>& m, const Vector6<S>& f) {
  Vector6<S> r;
  const auto v = m.template head<3>(), w = m.template tail<3>();
  const auto fl = f.template head<3>(), n = f.template tail<3>();
  r.template head<3>() = w.cross(fl);
  r.template tail<3>() = w.cross(n) + v.cross(fl);
  return r;
}

/// Matrix of m x (so that crossMotionMatrix(m) * x == crossMotion(m, x)).
template <class S>
inline Matrix6<S> crossMotionMatrix(const Vector6<S>& m) {
  Matrix6<S> X = Matrix6<S>::Zero();
  const auto V = SO3<S>::hat(m.template head<3>()), W = SO3<S>::hat(m.template tail<3>());
  X.template block<3, 3>(0, 0) = W;
  X.template block<3, 3>(0, 3) = V;
  X.template block<3, 3>(3, 3) = W;
  return X;
}

/// Matrix of m x* (= -crossMotionMatrix(m)^T).
template <class S>
inline Matrix6<S> crossForceMatrix(const Vector6<S>& m) {
  return -crossMotionMatrix(m).transpose();
}

/// Motion in B -> motion in A, X = X_AB.
template <class S>
inline Vector6<S> actMotion(const SE3<S>& X, const Vector6<S>& m) {
  Vector6<S> r;
  r.template tail<3>() = X.rotationMatrix() * m.template tail<3>();
  r.template head<3>() =
      X.rotationMatrix() * m.template head<3>() + X.translation().cross(r.template tail<3>());
  return r;
}

/// Motion in A -> motion in B, X = X_AB.
template <class S>
inline Vector6<S> actInvMotion(const SE3<S>& X, const Vector6<S>& m) {
  Vector6<S> r;
  const auto& R = X.rotationMatrix();
  r.template tail<3>() = R.transpose() * m.template tail<3>();
  r.template head<3>() = R.transpose() * (m.template head<3>() - X.translation().cross(m.template tail<3>()));
  return r;
}

/// Force in B -> force in A, X = X_AB.
template <class S>
inline Vector6<S> actForce(const SE3<S>& X, const Vector6<S>& f) {
  Vector6<S> r;
  r.template head<3>() = X.rotationMatrix() * f.template head<3>();
  r.template tail<3>() =
      X.rotationMatrix() * f.template tail<3>() + X.translation().cross(r.template head<3>());
  return r;
}

/// Spatial inertia of a rigid body, stored about the frame origin: mass m, first moment
/// h = m c (c = centre of mass) and rotational inertia I_o about the origin. Sums are plain sums.
template <class S>
struct Inertia {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  using Matrix3 = Eigen::Matrix<S, 3, 3>;

  S mass = S(0);
  Vector3 first_moment = Vector3::Zero();  // m c
  Matrix3 rotational = Matrix3::Zero();    // about the frame origin

  /// From mass, centre of mass and inertia about the centre of mass (URDF's <inertial>).
  static Inertia fromMassComInertia(S mass, const Vector3& com, const Matrix3& inertia_at_com) {
    Inertia I;
    I.mass = mass;
    I.first_moment = mass * com;
    const Matrix3 C = SO3<S>::hat(com);
    I.rotational = inertia_at_com - mass * C * C;
    return I;
  }
  Vector3 com() const { return mass > S(0) ? Vector3(first_moment / mass) : Vector3::Zero(); }
  Matrix3 inertiaAtCom() const {
    const Matrix3 C = SO3<S>::hat(com());
    return rotational + mass * C * C;
  }

  /// Momentum I * m of a body moving with spatial velocity m.
  inline Vector6<S> operator*(const Vector6<S>& m) const {
    Vector6<S> r;
    const auto v = m.template head<3>(), w = m.template tail<3>();
    r.template head<3>() = mass * v - first_moment.cross(w);
    r.template tail<3>() = rotational * w + first_moment.cross(v);
    return r;
  }
  Inertia& operator+=(const Inertia& o) {
    mass += o.mass;
    first_moment += o.first_moment;
    rotational += o.rotational;
    return *this;
  }
  friend Inertia operator+(Inertia a, const Inertia& b) { return a += b; }

  /// This inertia (given in B) expressed in A, X = X_AB.
  inline Inertia transformed(const SE3<S>& X) const {
    Inertia r;
    transformInto<false>(X, r);
    return r;
  }

  /// out += this inertia (given in B) expressed in A, X = X_AB: transformed() without a
  /// temporary, for the recursions that sum a child into its parent.
  inline void addTransformedTo(const SE3<S>& X, Inertia& out) const { transformInto<true>(X, out); }

  /// 6x6 matrix form [[m 1, -h^], [h^, I_o]].
  Matrix6<S> matrix() const {
    Matrix6<S> M;
    matrix(M);
    return M;
  }
  /// The same, written into out (no 6x6 temporary).
  inline void matrix(Matrix6<S>& out) const {
    out.setZero();
    for (int r = 0; r < 3; ++r) {
      out(r, r) = mass;
      for (int c = 0; c < 3; ++c) out(r + 3, c + 3) = rotational(r, c);
    }
    // h^ = [0, -h2, h1; h2, 0, -h0; -h1, h0, 0] below, its transpose -h^ above.
    const Vector3& h = first_moment;
    out(4, 0) = out(0, 4) = h(2);
    out(5, 0) = out(0, 5) = -h(1);
    out(3, 1) = out(1, 3) = -h(2);
    out(5, 1) = out(1, 5) = h(0);
    out(3, 2) = out(2, 3) = h(1);
    out(4, 2) = out(2, 4) = -h(0);
  }

  template <class NewScalar>
  Inertia<NewScalar> cast() const {
    Inertia<NewScalar> r;
    r.mass = NewScalar(mass);
    r.first_moment = first_moment.template cast<NewScalar>();
    r.rotational = rotational.template cast<NewScalar>();
    return r;
  }

 private:
  /// out = (or +=, with add) this inertia expressed in A, X = X_AB: one formula for both.
  template <bool add>
  inline void transformInto(const SE3<S>& X, Inertia& out) const {
    const auto put = [](S& target, S value) {
      if constexpr (add)
        target += value;
      else
        target = value;
    };
    const Matrix3& R = X.rotationMatrix();
    const Vector3& p = X.translation();
    const Vector3 h_rot = R * first_moment;
    put(out.mass, mass);
    for (int i = 0; i < 3; ++i) put(out.first_moment(i), h_rot(i) + mass * p(i));
    // Parallel-axis theorem about the new origin: I_o' = R I_o R^T - (p^ h'^ + h'^ p^ + m p^ p^)
    // with h' = R h, using a^ b^ = b a^T - (a . b) 1 to avoid 3x3 products.
    // The result is symmetric: its upper triangle, mirrored.
    const Matrix3 RI = R * rotational;
    const S diagonal_shift = S(2) * p.dot(h_rot) + mass * p.squaredNorm();
    for (int c = 0; c < 3; ++c)
      for (int i = 0; i <= c; ++i) {
        const S rotated = RI(i, 0) * R(c, 0) + RI(i, 1) * R(c, 1) + RI(i, 2) * R(c, 2);
        const S shift = h_rot(i) * p(c) + p(i) * h_rot(c) + mass * p(i) * p(c);
        const S value = rotated - shift + (i == c ? diagonal_shift : S(0));
        put(out.rotational(i, c), value);
        if (i != c) put(out.rotational(c, i), value);
      }
  }
};

}  // namespace poseservo::robot
