// libFuzzer target: the BOP JSON readers. The first byte picks the reader, the rest is the file.
#include "fuzz_input.hpp"
#include "poseservo/dataset/bop.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  if (size < 1) return 0;
  const std::string path = fuzz::writeInput(data + 1, size - 1, "bop.json");
  fuzz::expectCleanOutcome(
      [&] {
        switch (data[0] % 6) {
          case 0:
            (void)bop::readModelsInfo(path);
            break;
          case 1:
            (void)bop::readSceneCamera(path);
            break;
          case 2:
            (void)bop::readSceneGt(path);
            break;
          case 3:
            (void)bop::readSceneGtInfo(path);
            break;
          case 4:
            (void)bop::readCameraInfo(path);
            break;
          default:
            (void)bop::readTargets(path);
            break;
        }
      },
      path);
  return 0;
}
