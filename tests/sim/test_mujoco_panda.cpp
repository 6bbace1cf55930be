// The MuJoCo plant: the MJCF written from the description is the same multibody as poseservo's
// model (checked through MuJoCo's own algorithms), the plant holds and falls as the own plant does,
// and its motion under the same torques stays close to the own RK4 plant's.

#include <cmath>
#include <memory>

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include "poseservo/core/config.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/robot/description.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/sim/mujoco_panda.hpp"
#include "poseservo/sim/panda_servo.hpp"
#include "support/mujoco_fixtures.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo {
namespace {

// Compiles MJCF text (through a temporary file: the test's own path, not the plant's).
mjModel* compile(const std::string& xml) {
  const std::string path = ::testing::TempDir() + "poseservo_test_mujoco_panda.xml";
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    std::fputs(xml.c_str(), f);
    std::fclose(f);
  }
  char error[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
  std::remove(path.c_str());
  EXPECT_NE(m, nullptr) << error;
  return m;
}

TEST(MujocoMjcf, TheWrittenModelIsTheSameMultibodyAsPoseservos) {
  const robot::RobotDescription description = robot::parseUrdfFile(dataPath("panda.urdf"));
  MujocoModelOptions options;
  options.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.03}};
  options.limits = false;
  mjModel* m = compile(mujocoXml(description, options));
  ASSERT_NE(m, nullptr);
  mjData* d = mj_makeData(m);
  // poseservo's model with the inertias MuJoCo compiled (it diagonalises them to ~1e-8: see
  // tests/robot/test_mujoco_dynamics.cpp), so that the comparison is of the structure alone.
  const robot::RobotDescription same = test::withMujocoInertias(description, m);
  robot::BuildOptions locked;
  locked.locked_joints = options.locked_joints;
  const robot::Modeld model = robot::buildModel(same, locked);
  robot::Datad data(model);
  ASSERT_EQ(m->nv, 7);
  for (int j = 1; j < model.njoints; ++j)  // same order: both depth first in the URDF's order
    ASSERT_EQ(mj_name2id(m, mjOBJ_JOINT, model.joint_names[std::size_t(j)].c_str()), j - 1);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-1, 1);
  for (int n = 0; n < 50; ++n) {
    Eigen::VectorXd q(7), v(7), a(7);
    for (int i = 0; i < 7; ++i) q(i) = 2 * unit(rng), v(i) = 2 * unit(rng), a(i) = 5 * unit(rng);
    Eigen::Map<Eigen::VectorXd>(d->qpos, 7) = q, Eigen::Map<Eigen::VectorXd>(d->qvel, 7) = v;
    Eigen::Map<Eigen::VectorXd>(d->qacc, 7) = a;
    mj_inverse(m, d);
    const Eigen::VectorXd tau = robot::rnea(model, data, q, v, a);
    EXPECT_LT((tau - Eigen::Map<const Eigen::VectorXd>(d->qfrc_inverse, 7)).norm(), 1e-12 * tau.norm()) << n;
    // The camera's link, through the locked fingers' parent: the same placement.
    robot::forwardKinematics(model, data, q);
    const SE3d& X_BC = robot::updateFramePlacement(model, data, model.frameId("camera_optical_frame"));
    const int cam = mj_name2id(m, mjOBJ_BODY, "camera_optical_frame");
    EXPECT_LT((X_BC.translation() - Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * cam)).norm(), 1e-14);
    const int finger = mj_name2id(m, mjOBJ_BODY, "panda_rightfinger");  // locked at 0.03
    const SE3d& X_BF = robot::updateFramePlacement(model, data, model.frameId("panda_rightfinger"));
    EXPECT_LT((X_BF.translation() - Eigen::Map<const Eigen::Vector3d>(d->xpos + 3 * finger)).norm(), 1e-14);
  }
  mj_deleteData(d);
  mj_deleteModel(m);
  EXPECT_THROW(mujocoXml(description, MujocoModelOptions{{{"no_such_joint", 0.0}}}), InputError);
}

TEST(MujocoPanda, HoldsStillOnItsGravityTorqueAndFallsWithout) {
  const robot::Modeld model = test::pandaModel();
  PlantConfig config;
  config.engine = "mujoco";
  config.mass_scale = 1.1, config.coulomb_friction = 0.0;
  const std::unique_ptr<Plant> plant = makePlant(model, config, pandaReadyPose());
  // The plant's own masses (1.1 x) hold it; the nominal ones do not.
  const SimulatedPanda reference(model, config, pandaReadyPose());
  robot::Datad data(reference.model());
  for (int k = 0; k < 500; ++k)
    plant->step(robot::computeGeneralizedGravity(reference.model(), data, plant->state().head(7)));
  EXPECT_LT((plant->state().head(7) - pandaReadyPose()).norm(), 1e-5);
  EXPECT_NEAR(plant->time(), 0.5, 1e-9);
  const std::unique_ptr<Plant> wrong = makePlant(model, config, pandaReadyPose());
  robot::Datad nominal(model);
  for (int k = 0; k < 500; ++k)
    wrong->step(robot::computeGeneralizedGravity(model, nominal, wrong->state().head(7)));
  EXPECT_GT((wrong->state().head(7) - pandaReadyPose()).norm(), 1e-3);
  EXPECT_THROW(wrong->step(Eigen::VectorXd::Constant(7, std::nan(""))), InvalidArgument);
  wrong->step(Eigen::VectorXd::Constant(7, 1e4));
  EXPECT_TRUE(wrong->appliedTorque().isApprox(model.effort_limit));
}

TEST(MujocoPanda, MovesAsTheOwnPlantUnderTheSameTorques) {
  // Same parameters, no friction (the two friction models differ by design), 0.3 s of a torque
  // that swings every joint: MuJoCo's RK4 against the own RK4, both at 1 kHz. What is left is
  // MuJoCo's diagonalised inertias (~1e-8 relative) integrated.
  const robot::Modeld model = test::pandaModel();
  PlantConfig config;
  config.coulomb_friction = 0.0;
  SimulatedPanda own(model, config, pandaReadyPose());
  config.engine = "mujoco";
  const std::unique_ptr<Plant> mujoco = makePlant(model, config, pandaReadyPose());
  robot::Datad data(own.model());
  double worst = 0, travelled = 0;
  for (int k = 0; k < 300; ++k) {
    const Eigen::VectorXd q = own.state().head(7);
    Eigen::VectorXd tau = robot::computeGeneralizedGravity(own.model(), data, q);
    for (int i = 0; i < 7; ++i) tau(i) += 0.1 * model.effort_limit(i) * std::sin(0.02 * k + i);
    own.step(tau), mujoco->step(tau);
    worst = std::max(worst, (own.state() - mujoco->state()).head(7).norm());
    travelled = std::max(travelled, (own.state().head(7) - pandaReadyPose()).norm());
  }
  std::printf("travelled %.3f rad, worst difference %.2e rad\n", travelled, worst);
  EXPECT_GT(travelled, 0.1);  // rad: a real motion
  EXPECT_LT(worst, 1e-6);     // rad (measured 6e-8)
}

TEST(MujocoPanda, TheEngineIsChosenByNameAndABadOneIsRefused) {
  const robot::Modeld model = test::pandaModel();
  PlantConfig config;
  EXPECT_NE(dynamic_cast<SimulatedPanda*>(makePlant(model, config, pandaReadyPose()).get()), nullptr);
  config.engine = "mujoco";
  EXPECT_NE(dynamic_cast<MujocoPanda*>(makePlant(model, config, pandaReadyPose()).get()), nullptr);
  config.engine = "bullet";
  EXPECT_THROW(makePlant(model, config, pandaReadyPose()), InputError);
  ConfigMap map = ConfigMap::fromString("engine: bullet\n", "plant.yaml");
  try {
    PlantConfig read;
    readConfig(map, read);
    FAIL() << "accepted engine: bullet";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("plant.yaml:1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bullet"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(mujocoAvailable());
}

}  // namespace
}  // namespace poseservo
