#!/usr/bin/env bash
# Installs the Debian 12 packages poseservo builds, tests and runs with (only what is missing).
set -euo pipefail
packages=(
  cmake ninja-build g++ pkg-config
  libeigen3-dev libyaml-cpp-dev nlohmann-json3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-calib3d-dev libopencv-videoio-dev
  liburdfdom-dev libassimp-dev libsuitesparse-dev libembree-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libmujoco-dev libegl-dev libegl-mesa0 libgl1-mesa-dri  # MuJoCo's plant and headless camera (optional)
  cyclonedds-dev cyclonedds-tools  # ROS 2 topics over DDS (optional): the ros2/ layer and apps
  clang libclang-rt-14-dev  # the fuzz targets (libFuzzer); not needed to build or use the library
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# --missing: only print what is not installed (for callers that run apt-get themselves).
if [ "${1:-}" = "--missing" ]; then
  echo "${missing[*]}"
  exit 0
fi
if ((${#missing[@]})); then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "installing: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "all ${#packages[@]} packages already installed"
fi
