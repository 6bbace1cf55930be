#include "poseservo/sim/mujoco_panda.hpp"

#include <vector>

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

}  // namespace

MujocoPanda::MujocoPanda(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0)
    : impl_(std::make_unique<Impl>()), applied_(Eigen::VectorXd::Zero(nominal.nv)) {
  checkPlantArguments("MujocoPanda", config, nominal, q0);
  const std::string urdf = dataPath("panda.urdf");
  MujocoModelOptions options;
  options.locked_joints = pandaLockedJoints();
  options.mass_scale = config.mass_scale, options.damping = config.damping;
  options.frictionloss = config.coulomb_friction, options.timestep = config.dt;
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
