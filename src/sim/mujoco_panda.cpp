#include "poseservo/sim/mujoco_panda.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Geometry>

#include <mujoco/mujoco.h>

#include "mujoco_files.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

bool mujocoAvailable() { return true; }

// ---- MujocoPanda -------------------------------------------------------------------------------

struct MujocoPanda::Impl {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  std::vector<int> qpos, dof;  // the nominal model's dof i -> MuJoCo's qpos / dof index
  Eigen::VectorXd effort, disturbance;
  int object_body = -1, object_mocap = -1;
  ~Impl() {
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }
};

namespace {

// Compiles MJCF text through MuJoCo's in-memory file system.
mjModel* compileMjcf(const std::string& xml, const std::string& source) {
  detail::MujocoFiles files;
  const std::string name = "poseservo_panda.xml";
  if (!files.add(name, xml))
    throw InputError({source, -1, ""}, "MuJoCo: could not hold the model in its virtual file system");
  std::string error;
  mjModel* m = files.compile(name, error);
  if (!m) throw InputError({source, -1, ""}, "MuJoCo could not compile the model: " + error);
  return m;
}

// The table and the object of `world` as MJCF boxes.
void addWorld(const PlantWorld& world, MujocoModelOptions& options) {
  if (!std::isnan(world.table_top)) {
    require(std::isfinite(world.table_top) && world.table_x.allFinite() && world.table_y.allFinite() &&
                world.table_x(1) > world.table_x(0) && world.table_y(1) > world.table_y(0),
            "MujocoPanda: PlantWorld's table needs a finite top and table_x, table_y as (min, max), got top ",
            world.table_top, ", x ", world.table_x.transpose(), ", y ", world.table_y.transpose());
    constexpr double thickness = 0.05;
    MujocoBox table;
    table.center << world.table_x.mean(), world.table_y.mean(), world.table_top - thickness / 2;
    table.half_extents << (world.table_x(1) - world.table_x(0)) / 2,
        (world.table_y(1) - world.table_y(0)) / 2, thickness / 2;
    options.table = table;
  }
  if (!world.object_half_extents.isZero()) {
    require(world.object_half_extents.allFinite() && (world.object_half_extents.array() > 0).all() &&
                world.object_center.allFinite(),
            "MujocoPanda: PlantWorld's object needs positive half extents, got ",
            world.object_half_extents.transpose());
    options.object = MujocoBox{world.object_center, world.object_half_extents};
  }
}

}  // namespace

MujocoPanda::MujocoPanda(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0,
                         const PlantWorld& world)
    : impl_(std::make_unique<Impl>()), applied_(Eigen::VectorXd::Zero(nominal.nv)) {
  checkPlantArguments("MujocoPanda", config, nominal, q0);
  const std::string urdf = dataPath("panda.urdf");
  MujocoModelOptions options;
  options.locked_joints = pandaLockedJoints();
  options.mass_scale = config.mass_scale, options.damping = config.damping;
  options.frictionloss = config.coulomb_friction, options.timestep = config.dt;
  options.collision_radius = config.collision_radius, options.armature = config.armature;
  addWorld(world, options);
  Impl& s = *impl_;
  s.m = compileMjcf(mujocoXml(robot::parseUrdfFile(urdf), options), urdf);
  s.d = mj_makeData(s.m);
  require(s.m->nv == nominal.nv, "MujocoPanda: MuJoCo's model has ", s.m->nv, " dofs, the nominal ",
          nominal.nv);
  for (int j = 1; j < nominal.njoints; ++j) {
    const int id = mj_name2id(s.m, mjOBJ_JOINT, nominal.joint_names[std::size_t(j)].c_str());
    require(id >= 0, "MujocoPanda: no MuJoCo joint '", nominal.joint_names[std::size_t(j)], "'");
    s.qpos.push_back(s.m->jnt_qposadr[id]), s.dof.push_back(s.m->jnt_dofadr[id]);
  }
  s.effort = nominal.effort_limit;
  s.disturbance = config.disturbance.size() ? config.disturbance : Eigen::VectorXd::Zero(nominal.nv);
  for (int i = 0; i < nominal.nv; ++i) s.d->qpos[s.qpos[std::size_t(i)]] = q0(i);
  s.object_body = mj_name2id(s.m, mjOBJ_BODY, "object");
  if (s.object_body >= 0) s.object_mocap = s.m->body_mocapid[s.object_body];
  if (options.object) moveObject(world.X_BO0);
  mj_forward(s.m, s.d);
}

MujocoPanda::~MujocoPanda() = default;

void MujocoPanda::step(const Eigen::VectorXd& tau) {
  Impl& s = *impl_;
  require(tau.size() == applied_.size() && tau.allFinite(), "MujocoPanda::step: tau must have ",
          applied_.size(), " finite entries");
  applied_ = tau.cwiseMax(-s.effort).cwiseMin(s.effort);
  for (int i = 0; i < applied_.size(); ++i)
    s.d->qfrc_applied[s.dof[std::size_t(i)]] = applied_(i) + s.disturbance(i);
  mj_step(s.m, s.d);
  contact_periods_ += s.d->ncon > 0;
}

void MujocoPanda::moveObject(const SE3d& X_BO) {
  const Impl& s = *impl_;
  if (s.object_mocap < 0) return;
  const Eigen::Quaterniond q(X_BO.rotationMatrix());
  mjtNum* pos = s.d->mocap_pos + 3 * s.object_mocap;
  mjtNum* quat = s.d->mocap_quat + 4 * s.object_mocap;
  for (int k = 0; k < 3; ++k) pos[k] = X_BO.translation()(k);
  quat[0] = q.w(), quat[1] = q.x(), quat[2] = q.y(), quat[3] = q.z();
}

SE3d MujocoPanda::objectPose() const {
  const Impl& s = *impl_;
  if (s.object_body < 0) return SE3d();
  const mjtNum* p = s.d->xpos + 3 * s.object_body;
  const mjtNum* q = s.d->xquat + 4 * s.object_body;
  return SE3d(
      SO3d::fromMatrix(Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix(), 1e-9),
      Eigen::Vector3d(p[0], p[1], p[2]));
}

int MujocoPanda::contactCount() const { return impl_->d->ncon; }

double MujocoPanda::lowestArmPoint() const {
  const Impl& s = *impl_;
  double lowest = std::numeric_limits<double>::infinity();
  for (int g = 0; g < s.m->ngeom; ++g) {
    if (s.m->geom_contype[g] != 1) continue;                   // the arm's geoms
    if (s.m->body_weldid[s.m->geom_bodyid[g]] == 0) continue;  // but not those fixed to the world
    const mjtNum* x = s.d->geom_xpos + 3 * g;
    const mjtNum* R = s.d->geom_xmat + 9 * g;  // row-major; column 2 is the capsule's axis
    const double r = s.m->geom_size[3 * g];
    double half = 0;
    if (s.m->geom_type[g] == mjGEOM_CAPSULE) half = s.m->geom_size[3 * g + 1];
    lowest = std::min(lowest, x[2] - half * std::abs(R[8]) - r);
  }
  return lowest;
}

Eigen::VectorXd MujocoPanda::state() const {
  const Impl& s = *impl_;
  const int n = int(applied_.size());
  Eigen::VectorXd x(2 * n);
  for (int i = 0; i < n; ++i)
    x(i) = s.d->qpos[s.qpos[std::size_t(i)]], x(n + i) = s.d->qvel[s.dof[std::size_t(i)]];
  return x;
}

double MujocoPanda::time() const { return impl_->d->time; }

}  // namespace poseservo
