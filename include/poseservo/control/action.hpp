#pragma once
/// Action models (the Crocoddyl way): a discrete-time model x' = f(x, u) with a cost l(x, u),
/// evaluated by calc() and differentiated by calcDiff() into a per-knot ActionData. Models are
/// immutable and may be shared between knots; each knot owns its data.
///
/// States live on a manifold with tangent dimension ndx: difference(x0, x1) = x1 (-) x0 and
/// integrate(x, dx) = x (+) dx. Derivatives are taken in the tangent space.

#include <memory>

#include <Eigen/Core>

namespace poseservo::control {

template <class S>
using VectorX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using MatrixX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

/// Results of a discrete action model at one knot.
template <class S>
struct ActionData {
  ActionData(int nx, int ndx, int nu);
  virtual ~ActionData() = default;

  VectorX<S> xnext;  ///< f(x, u)
  S cost = S(0);     ///< l(x, u)
  /// d f / d x (ndx x ndx), d f / d u (ndx x nu). Only valid after denseJacobians(*this) (a
  /// no-op unless calcDiff left them to the structure below).
  MatrixX<S> Fx, Fu;
  VectorX<S> Lx, Lu;         ///< cost gradient
  MatrixX<S> Lxx, Lxu, Luu;  ///< cost Hessian (Gauss-Newton for least squares)
  /// Optional structure of Fx and Fu for solvers to exploit, set by the Euler integrator of a
  /// second-order system (nv = ndx / 2): Fx = [I, dt I; 0, I] + G Ax and Fu = G Au with
  /// G = [dt^2 I; dt I]. euler_dt < 0: none.
  S euler_dt = S(-1);
  MatrixX<S> Ax, Au;  ///< d acceleration / d x (nv x ndx) and / d u (nv x nu)
  /// False while Fx and Fu are held by the structure only: the Euler integrator leaves them
  /// unwritten (a solver that uses the structure never reads them, and writing them was 3 % of
  /// an FDDP iteration on the Panda).
  bool dense_jacobians = true;
};

/// Writes d.Fx and d.Fu from euler_dt, Ax and Au where calcDiff left them to that structure;
/// afterwards they are the Jacobians of f whatever the model.
template <class S>
void denseJacobians(ActionData<S>& d);

template <class S>
class ActionModel {
 public:
  ActionModel(int nx, int ndx, int nu) : nx_(nx), ndx_(ndx), nu_(nu) {}
  virtual ~ActionModel() = default;

  virtual std::unique_ptr<ActionData<S>> createData() const {
    return std::make_unique<ActionData<S>>(nx_, ndx_, nu_);
  }
  /// xnext and cost.
  virtual void calc(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const = 0;
  /// Fx, Fu, Lx, Lu, Lxx, Lxu, Luu (after calc at the same point).
  virtual void calcDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const = 0;
  /// calc and calcDiff at one point. A model overrides it when both together cost less than
  /// one after the other (the free-dynamics knots: no ABA pass besides the derivatives').
  virtual void calcWithDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const {
    calc(data, x, u);
    calcDiff(data, x, u);
  }

  /// x1 (-) x0 into `dx` (resized to ndx only when its size differs: the solvers' workspaces
  /// are not reallocated).
  virtual void difference(const VectorX<S>& x0, const VectorX<S>& x1, VectorX<S>& dx) const { dx = x1 - x0; }
  /// x (+) dx into `out` (nx), as above. `out` must not be `x` or `dx`.
  virtual void integrate(const VectorX<S>& x, const VectorX<S>& dx, VectorX<S>& out) const { out = x + dx; }
  /// The same, returned (allocates).
  VectorX<S> difference(const VectorX<S>& x0, const VectorX<S>& x1) const {
    VectorX<S> dx(ndx_);
    difference(x0, x1, dx);
    return dx;
  }
  VectorX<S> integrate(const VectorX<S>& x, const VectorX<S>& dx) const {
    VectorX<S> out(nx_);
    integrate(x, dx, out);
    return out;
  }

  int nx() const { return nx_; }
  int ndx() const { return ndx_; }
  int nu() const { return nu_; }

 private:
  int nx_, ndx_, nu_;
};

/// Linear dynamics x' = A x + B u + c with quadratic cost 1/2 x^T Q x + 1/2 u^T R u + x^T N u
/// + q^T x + r^T u. The reference problem for solver tests (LQR has a closed-form solution).
template <class S>
class ActionModelLQR final : public ActionModel<S> {
 public:
  ActionModelLQR(MatrixX<S> A, MatrixX<S> B, VectorX<S> c, MatrixX<S> Q, MatrixX<S> R, MatrixX<S> N,
                 VectorX<S> q, VectorX<S> r);
  void calc(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;
  void calcDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;

  MatrixX<S> A, B, Q, R, N;
  VectorX<S> c, q, r;
};

extern template struct ActionData<double>;
extern template class ActionModelLQR<double>;

}  // namespace poseservo::control

#include "poseservo/control/action.hxx"
