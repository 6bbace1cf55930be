// Cross-check of the rigid-body algorithms against an independent implementation: MuJoCo
// (libmujoco-dev), on the same Panda (data/panda.urdf, fingers free: 9 DoF) and 100 random
// states. Conventions, stated once here:
// - MuJoCo compiles the URDF with fusestatic off, so every link keeps its own body and frame
//   (its body frame = the URDF link frame); it diagonalises each inertia (same physics).
// - MuJoCo stores each body's inertia as principal moments and axes, found by an iterative
//   eigen-solver that moves the URDF's values by up to ~4e-8 relative (0.70661 -> 0.7066099749).
//   The cross-check gives poseservo the inertias MuJoCo compiled (R diag(I) R^T about body_ipos),
//   so both run on the same numbers (then they agree to ~1e-15); with the URDF's own values they
//   differ by ~2e-8 (RNEA, M) and ~4e-7 (ABA, through the fingers' 15 g), which the last test bounds.
// - Passive forces (the URDF's joint damping), limits, friction loss and contacts are disabled:
//   poseservo's RNEA, CRBA and ABA are the rigid-body terms only.
// - Armature: both add it to the mass matrix diagonal (MuJoCo's dof_armature, poseservo's
//   Model::armature); checked at 0 (the URDF) and at 0.1 on every joint.
// - MuJoCo's qfrc_inverse = M qacc + c(q, v) = RNEA; mj_forward's qacc with qfrc_applied = tau is
//   ABA's M^-1 (tau - c).

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include "poseservo/core/data_path.hpp"
#include "poseservo/robot/description.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "poseservo/robot/model.hpp"
#include "support/mujoco_fixtures.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::robot {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// data/panda.urdf with MuJoCo's compiler options added, written where MuJoCo can read it.
std::string mujocoUrdf() {
  std::ifstream in(dataPath("panda.urdf"));
  std::stringstream text;
  text << in.rdbuf();
  std::string urdf = text.str();
  const std::string robot_tag = "<robot name=\"panda\">";
  const auto at = urdf.find(robot_tag);
  if (at == std::string::npos) return {};
  urdf.insert(at + robot_tag.size(),
              "<mujoco><compiler fusestatic=\"false\" discardvisual=\"true\"/></mujoco>");
  const auto path =
      std::filesystem::temp_directory_path() /
      ("poseservo_mujoco_panda_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
       std::to_string(std::random_device{}()) + ".urdf");
  std::ofstream(path) << urdf;
  return path.string();
}

/// The largest differences over a set of states.
struct Worst {
  double rnea = 0, crba = 0, aba = 0, placement = 0;
};

class MujocoPanda : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string path = mujocoUrdf();
    ASSERT_FALSE(path.empty());
    char error[1000] = "";
    m_ = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
    std::filesystem::remove(path);
    ASSERT_NE(m_, nullptr) << "MuJoCo could not compile the Panda: " << error;
    m_->opt.disableflags |= mjDSBL_PASSIVE | mjDSBL_LIMIT | mjDSBL_FRICTIONLOSS | mjDSBL_CONTACT;
    d_ = mj_makeData(m_);
    model_ = buildModel(test::withMujocoInertias(parseUrdfFile(dataPath("panda.urdf")), m_));
    data_ = Datad(model_);
    for (int k = 0; k < 3; ++k) m_->opt.gravity[k] = model_.gravity(k);
    // poseservo's dof i -> MuJoCo's dof, by joint name (both are depth-first, but need not agree).
    ASSERT_EQ(m_->nv, model_.nv);
    ASSERT_EQ(m_->nq, model_.nq);
    for (int j = 1; j < model_.njoints; ++j) {
      const int id = mj_name2id(m_, mjOBJ_JOINT, model_.joint_names[std::size_t(j)].c_str());
      ASSERT_GE(id, 0) << model_.joint_names[std::size_t(j)];
      dof_.push_back(m_->jnt_dofadr[id]);
      ASSERT_EQ(m_->jnt_qposadr[id], m_->jnt_dofadr[id]);  // hinge and slide joints only
    }
  }
  void TearDown() override {
    if (d_) mj_deleteData(d_);
    if (m_) mj_deleteModel(m_);
  }
  void setArmature(double armature) {
    model_.armature.setConstant(armature);
    for (int i = 0; i < m_->nv; ++i) m_->dof_armature[i] = armature;
  }
  // MuJoCo vectors in poseservo's dof order and back.
  VectorXd fromMujoco(const mjtNum* x) const {
    VectorXd out(model_.nv);
    for (int i = 0; i < model_.nv; ++i) out(i) = x[dof_[std::size_t(i)]];
    return out;
  }
  void toMujoco(const VectorXd& x, mjtNum* out) const {
    for (int i = 0; i < model_.nv; ++i) out[dof_[std::size_t(i)]] = x(i);
  }
  // A random state within the joint limits.
  void randomState(std::mt19937& rng, VectorXd& q, VectorXd& v, VectorXd& a) const {
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    q.resize(model_.nq), v.resize(model_.nv), a.resize(model_.nv);
    for (int i = 0; i < model_.nv; ++i) {
      const double lo = model_.lower_position_limit(i), hi = model_.upper_position_limit(i);
      q(i) = lo + (hi - lo) * 0.5 * (1.0 + unit(rng));
      v(i) = model_.velocity_limit(i) * unit(rng);
      a(i) = 5.0 * unit(rng);
    }
  }
  Worst compareRandomStates(int count);

  Modeld model_ = test::pandaModel(true);  // replaced in SetUp by the same with MuJoCo's inertias
  Datad data_{model_};
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  std::vector<int> dof_;
};

double relativeError(const Eigen::Ref<const MatrixXd>& ours, const Eigen::Ref<const MatrixXd>& theirs) {
  return (ours - theirs).norm() / std::max(1.0, theirs.norm());
}

Worst MujocoPanda::compareRandomStates(int count) {
  std::mt19937 rng(20261218);
  VectorXd q, v, a;
  MatrixXd M_mj(model_.nv, model_.nv), M_ours_mj_order(model_.nv, model_.nv);
  Worst worst;
  for (int n = 0; n < count; ++n) {
    randomState(rng, q, v, a);
    toMujoco(q, d_->qpos), toMujoco(v, d_->qvel), toMujoco(a, d_->qacc);
    mj_inverse(m_, d_);
    worst.rnea =
        std::max(worst.rnea, relativeError(rnea(model_, data_, q, v, a), fromMujoco(d_->qfrc_inverse)));
    mj_fullM(m_, M_mj.data(), d_->qM);  // row-major in MuJoCo; symmetric, so the same
    crba(model_, data_, q);
    for (int i = 0; i < model_.nv; ++i)
      for (int j = 0; j < model_.nv; ++j)
        M_ours_mj_order(dof_[std::size_t(i)], dof_[std::size_t(j)]) = data_.M(i, j);
    worst.crba = std::max(worst.crba, relativeError(M_ours_mj_order, M_mj));
    // Forward dynamics under a random torque within the effort limits.
    const VectorXd tau = model_.effort_limit.cwiseProduct(VectorXd::Random(model_.nv));
    toMujoco(tau, d_->qfrc_applied);
    mj_forward(m_, d_);
    worst.aba = std::max(worst.aba, relativeError(aba(model_, data_, q, v, tau), fromMujoco(d_->qacc)));
    // Every link's frame: MuJoCo's body pose against poseservo's frame placement.
    forwardKinematics(model_, data_, q);
    updateFramePlacements(model_, data_);
    for (int b = 1; b < m_->nbody; ++b) {
      const char* name = mj_id2name(m_, mjOBJ_BODY, b);
      EXPECT_TRUE(name && model_.hasFrame(name)) << (name ? name : "(unnamed body)");
      if (!name || !model_.hasFrame(name)) continue;
      const SE3d& X_WF = data_.oMf[std::size_t(model_.frameId(name))];
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(d_->xmat + 9 * b);
      const Eigen::Map<const Eigen::Vector3d> p(d_->xpos + 3 * b);
      worst.placement =
          std::max({worst.placement, (X_WF.translation() - p).norm(), (X_WF.rotationMatrix() - R).norm()});
    }
  }
  std::printf("worst relative error over %d states: RNEA %.1e, CRBA %.1e, ABA %.1e; frame placement %.1e\n",
              count, worst.rnea, worst.crba, worst.aba, worst.placement);
  return worst;
}

void expectEqual(const Worst& worst) {
  EXPECT_LT(worst.rnea, 1e-8);
  EXPECT_LT(worst.crba, 1e-8);
  EXPECT_LT(worst.aba, 1e-8);
  EXPECT_LT(worst.placement, 1e-10);  // metres and rotation-matrix entries
}

TEST_F(MujocoPanda, RneaCrbaAbaAndFramePlacementsEqualMujocosOn100States) {
  ASSERT_EQ(m_->nbody, 1 + 14);  // the world and every URDF link (none fused)
  expectEqual(compareRandomStates(100));
}

TEST_F(MujocoPanda, ArmatureEntersBothTheSameWay) {
  setArmature(0.1);
  expectEqual(compareRandomStates(100));
}

TEST_F(MujocoPanda, WithTheUrdfsOwnInertiasTheDifferenceIsMujocosEigenSolver) {
  model_ = test::pandaModel(true), data_ = Datad(model_);
  const Worst worst = compareRandomStates(100);
  EXPECT_LT(worst.crba, 1e-6);
  EXPECT_LT(worst.aba, 1e-5);
  EXPECT_GT(worst.crba, 1e-9);  // if this fails, MuJoCo stores inertias exactly: tighten the tests above
}

}  // namespace
}  // namespace poseservo::robot
