#pragma once
/// Least-squares costs l = 1/2 sum_i w_i r_i(x, u)^2 on a robot state x = (q, v), with exact
/// residual Jacobians (Gauss-Newton Hessians). Costs read the robot Data prepared by their action
/// model: calc() after forwardKinematics(q), calcDiff() after computeJointJacobians(q). A cost
/// may use the rest of the Data as scratch.

#include <memory>
#include <string>
#include <vector>

#include "poseservo/control/action.hpp"
#include "poseservo/robot/model.hpp"

namespace poseservo::control {

template <class S>
struct CostData {
  CostData(int nr, int ndx, int nu)
      : r(VectorX<S>::Zero(nr)),
        Rx(MatrixX<S>::Zero(nr, ndx)),
        Ru(MatrixX<S>::Zero(nr, nu)),
        Lx(VectorX<S>::Zero(ndx)),
        Lu(VectorX<S>::Zero(nu)),
        Lxx(MatrixX<S>::Zero(ndx, ndx)),
        Lxu(MatrixX<S>::Zero(ndx, nu)),
        Luu(MatrixX<S>::Zero(nu, nu)),
        Wr(VectorX<S>::Zero(nr)),
        w(VectorX<S>::Zero(nr)),
        WRx(MatrixX<S>::Zero(nr, ndx)),
        WRu(MatrixX<S>::Zero(nr, nu)),
        frame_jacobian(6, ndx / 2) {
    frame_jacobian.setZero();
  }
  VectorX<S> r;
  MatrixX<S> Rx, Ru;
  S cost = S(0);
  /// Filled by CostModel::calcDiff; CostSum adds the terms straight into its own sums instead.
  VectorX<S> Lx, Lu;
  MatrixX<S> Lxx, Lxu, Luu;
  VectorX<S> Wr;  ///< weights times the residual (workspace)
  /// The term's weights times its sum weight (workspace): stored, since folding the product into
  /// the fixed-size Gauss-Newton product measured 2 % slower per FDDP iteration.
  VectorX<S> w;
  MatrixX<S> WRx, WRu;                                 ///< weights times the residual Jacobians (workspace)
  Eigen::Matrix<S, 6, Eigen::Dynamic> frame_jacobian;  ///< workspace of the frame costs
};

/// Which parts of a residual's Jacobian [Rq Rv | Ru] can be non-zero. The Gauss-Newton products
/// skip the rest: for the servo OCP's costs they are mostly zero or identity blocks.
struct ResidualStructure {
  bool q = true, v = true, u = true;  ///< the residual depends on q, on v, on u
  bool Rx_identity = false;           ///< Rx = I (nr == ndx)
  bool Ru_identity = false;           ///< Ru = I (nr == nu)
};

template <class S>
class CostModel {
 public:
  /// `weights` has one entry per residual (all >= 0).
  CostModel(const robot::Model<S>& model, int nu, VectorX<S> weights, ResidualStructure structure = {});
  virtual ~CostModel() = default;

  /// The data with the residual Jacobian's constant blocks written once: zero, and the identity
  /// where structure() says so (residualDiff writes only the blocks that vary).
  CostData<S> createData() const {
    CostData<S> d(nr(), 2 * model_.nv, nu_);
    if (structure_.Rx_identity) d.Rx.setIdentity();
    if (structure_.Ru_identity) d.Ru.setIdentity();
    return d;
  }
  void calc(CostData<S>& data, robot::Data<S>& robot_data, const VectorX<S>& x, const VectorX<S>& u) const;
  /// Residual Jacobians and data.Lx ... data.Luu (Gauss-Newton: Lxx = Rx^T W Rx, ...).
  void calcDiff(CostData<S>& data, robot::Data<S>& robot_data, const VectorX<S>& x,
                const VectorX<S>& u) const;
  /// Residual Jacobians, then adds `weight` times this cost's gradient and Gauss-Newton Hessian
  /// to the given sums (data.Lx ... are left alone).
  void calcDiffAdd(CostData<S>& data, robot::Data<S>& robot_data, const VectorX<S>& x, const VectorX<S>& u,
                   S weight, VectorX<S>& Lx, VectorX<S>& Lu, MatrixX<S>& Lxx, MatrixX<S>& Lxu,
                   MatrixX<S>& Luu) const;

  int nr() const { return int(weights_.size()); }
  const VectorX<S>& weights() const { return weights_; }
  void setWeights(const VectorX<S>& w);
  const ResidualStructure& structure() const { return structure_; }

 protected:
  virtual void residual(CostData<S>& data, robot::Data<S>& robot_data, const VectorX<S>& x,
                        const VectorX<S>& u) const = 0;
  /// data.Rx and data.Ru (data.r is already set by residual()): the blocks that vary. The blocks
  /// that structure() says are zero or identity hold that from createData(); a residualDiff that
  /// leaves a block zero writes nothing there either (the data's blocks start at zero).
  virtual void residualDiff(CostData<S>& data, robot::Data<S>& robot_data, const VectorX<S>& x,
                            const VectorX<S>& u) const = 0;
  const robot::Model<S>& model_;
  int nu_;

 private:
  VectorX<S> weights_;
  ResidualStructure structure_;
};

/// r = log6(X_ref^-1 X_world_frame(q)): the pose error of a frame, in the frame (linear first).
template <class S>
class FramePlacementCost final : public CostModel<S> {
 public:
  FramePlacementCost(const robot::Model<S>& model, int nu, int frame_id, const SE3<S>& X_ref,
                     VectorX<S> weights);
  void setReference(const SE3<S>& X_ref);
  const SE3<S>& reference() const { return X_ref_; }
  int frameId() const { return frame_id_; }

 protected:
  void residual(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;
  void residualDiff(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;

 private:
  int frame_id_;
  SE3<S> X_ref_;
};

/// r = v_frame(q, v) - v_ref: the frame's spatial velocity in its own axes (linear first).
template <class S>
class FrameVelocityCost final : public CostModel<S> {
 public:
  FrameVelocityCost(const robot::Model<S>& model, int nu, int frame_id, const robot::Vector6<S>& v_ref,
                    VectorX<S> weights);
  void setReference(const robot::Vector6<S>& v_ref);
  const robot::Vector6<S>& reference() const { return v_ref_; }

 protected:
  void residual(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;
  void residualDiff(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;

 private:
  int frame_id_;
  robot::Vector6<S> v_ref_;
};

/// r = x (-) x_ref = [q (-) q_ref; v - v_ref].
template <class S>
class StateCost final : public CostModel<S> {
 public:
  StateCost(const robot::Model<S>& model, int nu, VectorX<S> x_ref, VectorX<S> weights);
  void setReference(const VectorX<S>& x_ref);
  const VectorX<S>& reference() const { return x_ref_; }

 protected:
  void residual(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;
  void residualDiff(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;

 private:
  VectorX<S> x_ref_;
};

/// r = u - g(q): torque beyond gravity compensation (the servoing paper's control regulariser).
template <class S>
class ControlGravityCost final : public CostModel<S> {
 public:
  ControlGravityCost(const robot::Model<S>& model, VectorX<S> weights);

 protected:
  void residual(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;
  void residualDiff(CostData<S>&, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>& u) const override;
};

/// A weighted sum of named, switchable cost terms.
template <class S>
class CostSum {
 public:
  struct Term {
    std::string name;
    std::unique_ptr<CostModel<S>> cost;
    S weight = S(1);
    bool active = true;
  };
  struct Data {
    std::vector<CostData<S>> terms;
    S cost = S(0);
    VectorX<S> Lx, Lu;
    MatrixX<S> Lxx, Lxu, Luu;
  };

  CostSum(int ndx, int nu) : ndx_(ndx), nu_(nu) {}
  /// Adds a term; throws InvalidArgument on a duplicate name.
  CostModel<S>& add(const std::string& name, std::unique_ptr<CostModel<S>> cost, S weight = S(1));
  void setActive(const std::string& name, bool active);
  void setWeight(const std::string& name, S weight);
  /// The term's cost model, e.g. to update a reference; throws InvalidArgument if unknown.
  template <class Cost>
  Cost& get(const std::string& name) {
    return dynamic_cast<Cost&>(*term(name).cost);
  }
  Term& term(const std::string& name);
  const std::vector<Term>& terms() const { return terms_; }

  Data createData() const;
  void calc(Data& data, robot::Data<S>& robot_data, const VectorX<S>& x, const VectorX<S>& u) const;
  void calcDiff(Data& data, robot::Data<S>& robot_data, const VectorX<S>& x, const VectorX<S>& u) const;
  /// The same sums times `scale` written to the given outputs (ndx, nu, ndx x ndx, ndx x nu,
  /// nu x nu) instead of data's: a caller that keeps its own (scaled) copy saves one.
  void calcDiff(Data& data, robot::Data<S>& robot_data, const VectorX<S>& x, const VectorX<S>& u,
                VectorX<S>& Lx, VectorX<S>& Lu, MatrixX<S>& Lxx, MatrixX<S>& Lxu, MatrixX<S>& Luu,
                S scale = S(1)) const;

 private:
  int ndx_, nu_;
  std::vector<Term> terms_;
};

extern template class CostModel<double>;
extern template class FramePlacementCost<double>;
extern template class StateCost<double>;
extern template class FrameVelocityCost<double>;
extern template class ControlGravityCost<double>;
extern template class CostSum<double>;

}  // namespace poseservo::control

#include "poseservo/control/costs.hxx"
