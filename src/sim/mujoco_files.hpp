#pragma once
// Private to the sim layer: MuJoCo models compiled from files held in memory (MuJoCo's virtual
// file system), for the MuJoCo plant and the MuJoCo camera.
#include <cstring>
#include <memory>
#include <string>

#include <mujoco/mujoco.h>

namespace poseservo::detail {

class MujocoFiles {
 public:
  MujocoFiles() { mj_defaultVFS(vfs_.get()); }
  ~MujocoFiles() { mj_deleteVFS(vfs_.get()); }
  MujocoFiles(const MujocoFiles&) = delete;
  MujocoFiles& operator=(const MujocoFiles&) = delete;

  /// Adds a file of these bytes; false when the file system is full.
  bool add(const std::string& name, const std::string& bytes) {
    if (mj_makeEmptyFileVFS(vfs_.get(), name.c_str(), int(bytes.size())) != 0) return false;
    std::memcpy(vfs_->filedata[mj_findFileVFS(vfs_.get(), name.c_str())], bytes.data(), bytes.size());
    return true;
  }
  /// Compiles the MJCF file `main` (MuJoCo copies what it needs); null with MuJoCo's message in
  /// `error` when it cannot.
  mjModel* compile(const std::string& main, std::string& error) const {
    char message[1000] = "";
    mjModel* m = mj_loadXML(main.c_str(), vfs_.get(), message, sizeof message);
    if (!m) error = message;
    return m;
  }

 private:
  std::unique_ptr<mjVFS> vfs_ = std::make_unique<mjVFS>();  // ~2 MB: not on the stack
};

}  // namespace poseservo::detail
