// The MuJoCo plant: the MJCF written from the description is the same multibody as poseservo's
// model (checked through MuJoCo's own algorithms), the plant holds and falls as the own plant does,
// and its motion under the same torques stays close to the own RK4 plant's; its collision
// geometry adds no mass, the table stops a falling arm and the scripted object is where the
// script puts it.

#include <cmath>
#include <memory>

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include "poseservo/core/config.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/robot/description.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/robot/kinematics.hpp"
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
  MujocoModelOptions unknown;
  unknown.locked_joints = {{"no_such_joint", 0.0}};
  EXPECT_THROW(mujocoXml(description, unknown), InputError);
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

class MujocoPandaArmature : public ::testing::TestWithParam<double> {};

TEST_P(MujocoPandaArmature, MovesAsTheOwnPlantUnderTheSameTorques) {
  // Same parameters, no friction (the two friction models differ by design), 0.3 s of a torque
  // that swings every joint: MuJoCo's RK4 against the own RK4, both at 1 kHz, without and with
  // the plant's armature. What is left is MuJoCo's diagonalised inertias (~1e-8 relative)
  // integrated.
  const robot::Modeld model = test::pandaModel();
  PlantConfig config;
  config.coulomb_friction = 0.0;
  config.armature = GetParam();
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
INSTANTIATE_TEST_SUITE_P(WithoutAndWith, MujocoPandaArmature, ::testing::Values(0.0, 0.1));

// The world a scene gives the plant: its table and object.
PlantWorld sceneWorld(const robot::Modeld& model) {
  ServoSceneConfig config;
  config.perception = false;
  const ServoScene scene(model, "camera_optical_frame", pandaReadyPose(), config);
  return plantWorld(scene);
}

TEST(MujocoMjcf, CollisionGeometryAddsNoMassAndTouchesTheWorldOnly) {
  const robot::RobotDescription description = robot::parseUrdfFile(dataPath("panda.urdf"));
  MujocoModelOptions bare;
  bare.locked_joints = pandaLockedJoints();
  MujocoModelOptions world = bare;
  world.collision_radius = 0.06;
  world.table = MujocoBox{{0.7, 0.0, -0.025}, {0.45, 0.6, 0.025}};
  world.object = MujocoBox{{0.0, 0.0, 0.0}, {0.05, 0.04, 0.1}};
  mjModel* a = compile(mujocoXml(description, bare));
  mjModel* b = compile(mujocoXml(description, world));
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->ngeom, 0);
  EXPECT_TRUE(a->opt.disableflags & mjDSBL_CONTACT);
  EXPECT_FALSE(b->opt.disableflags & mjDSBL_CONTACT);
  ASSERT_EQ(b->nbody, a->nbody + 1);  // + the object's mocap body, after the arm's
  for (int i = 0; i < a->nbody; ++i) {
    EXPECT_EQ(a->body_mass[i], b->body_mass[i]) << i;
    for (int k = 0; k < 3; ++k) EXPECT_EQ(a->body_inertia[3 * i + k], b->body_inertia[3 * i + k]) << i;
  }
  int arm = 0;
  for (int g = 0; g < b->ngeom; ++g) {
    const bool of_arm = b->geom_bodyid[g] != 0 && b->geom_bodyid[g] != b->nbody - 1;
    arm += of_arm;
    EXPECT_EQ(b->geom_contype[g], of_arm ? 1 : 2) << g;
    EXPECT_EQ(b->geom_conaffinity[g], of_arm ? 2 : 1) << g;
  }
  EXPECT_EQ(arm, b->ngeom - 2);  // all but the table and the object
  EXPECT_GE(arm, 10);            // every link with mass: 8 bodies of the arm, the hand, two fingers
  mj_deleteModel(a);
  mj_deleteModel(b);
  world.table->half_extents.z() = 0;
  EXPECT_THROW(mujocoXml(description, world), InputError);
}

TEST(MujocoPanda, TheTablePushesBackAnArmPressedOntoIt) {
  const robot::Modeld model = test::pandaModel();
  PlantWorld world = sceneWorld(model);
  world.object_half_extents.setZero();  // the table alone
  ASSERT_TRUE(std::isfinite(world.table_top));
  PlantConfig config;
  config.engine = "mujoco";
  config.mass_scale = 1.0;
  MujocoPanda without(model, config, pandaReadyPose());
  MujocoPanda with(model, config, pandaReadyPose(), world);
  EXPECT_GT(with.lowestArmPoint(), world.table_top + 0.2);  // m: clear of the table at the start
  EXPECT_EQ(with.contactCount(), 0);
  // A joint PD (gravity held) to the ready pose with the shoulder (joint 2) pitched 1.2 rad
  // forward: the hand would go into the table.
  robot::Datad data(model);
  Eigen::VectorXd q_goal = pandaReadyPose();
  q_goal(1) += 1.2;
  double lowest_without = 1e9, lowest_with = 1e9;
  for (int k = 0; k < 2000; ++k) {  // 2 s
    for (MujocoPanda* plant : {&without, &with}) {
      const Eigen::VectorXd x = plant->state();
      plant->step(robot::computeGeneralizedGravity(model, data, x.head(7)) + 100.0 * (q_goal - x.head(7)) -
                  20.0 * x.tail(7));
    }
    lowest_without = std::min(lowest_without, without.lowestArmPoint());
    lowest_with = std::min(lowest_with, with.lowestArmPoint());
  }
  std::printf(
      "table top %.3f m; lowest arm point %.3f m without the table, %.3f m with it; %ld periods in contact\n",
      world.table_top, lowest_without, lowest_with, with.contactPeriods());
  EXPECT_LT(lowest_without, world.table_top - 0.05);  // the arm goes through where the table is
  EXPECT_GT(lowest_with, world.table_top - 0.015);    // and stops on it (soft contact: 6 mm in at the impact)
  EXPECT_GT(with.contactPeriods(), 100);
  EXPECT_EQ(without.contactPeriods(), 0);
  std::printf("at the end: %d contacts, joint speed %.2f rad/s, lowest point %.4f m\n", with.contactCount(),
              with.state().tail(7).norm(), with.lowestArmPoint());
  EXPECT_GT(with.contactCount(), 0);             // still pressed onto it
  EXPECT_LT(with.state().tail(7).norm(), 0.05);  // rad/s, at rest there (measured 0.01)
}

TEST(MujocoPanda, TheObjectIsWhereItsScriptPutsItAndPushesTheArm) {
  const robot::Modeld model = test::pandaModel();
  const PlantWorld world = sceneWorld(model);
  PlantConfig config;
  config.engine = "mujoco";
  config.mass_scale = 1.0;
  MujocoPanda plant(model, config, pandaReadyPose(), world);
  EXPECT_LT((plant.objectPose().inverse() * world.X_BO0).log().norm(), 1e-12);
  robot::Datad data(model);
  const auto hold = [&] { return robot::computeGeneralizedGravity(model, data, plant.state().head(7)); };
  const SE3d X_BO = SE3d(SO3d::rotZ(0.4), Eigen::Vector3d(0.01, -0.02, 0.0)) * world.X_BO0;
  plant.moveObject(X_BO);
  plant.step(hold());
  EXPECT_LT((plant.objectPose().inverse() * X_BO).log().norm(), 1e-12);
  EXPECT_EQ(plant.contactPeriods(), 0);
  // Lift the object into the hand, 0.5 m above it: the hand is pushed away.
  robot::forwardKinematics(model, data, pandaReadyPose());
  const Eigen::Vector3d camera_before =
      robot::updateFramePlacement(model, data, model.frameId("camera_optical_frame")).translation();
  for (int k = 0; k < 500; ++k) {
    plant.moveObject(SE3d::fromTranslation({0.0, 0.0, std::min(0.45, 0.002 * k)}) * world.X_BO0);
    plant.step(hold());
  }
  robot::forwardKinematics(model, data, plant.state().head(7));
  const Eigen::Vector3d camera_after =
      robot::updateFramePlacement(model, data, model.frameId("camera_optical_frame")).translation();
  std::printf("camera raised by %.1f mm, %ld periods in contact\n",
              1000 * (camera_after.z() - camera_before.z()), plant.contactPeriods());
  EXPECT_GT(plant.contactPeriods(), 10);
  EXPECT_GT(camera_after.z() - camera_before.z(), 0.02);  // m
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
