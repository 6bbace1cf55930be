// libFuzzer target: meshes from PLY files (the project's header and body check, then assimp).
#include "fuzz_input.hpp"
#include "poseservo/geometry/mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  const std::string path = fuzz::writeInput(data, size, "mesh.ply");
  fuzz::expectCleanOutcome([&] { (void)loadMesh(path); }, path);
  return 0;
}
