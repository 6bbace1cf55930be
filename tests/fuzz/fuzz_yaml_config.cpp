// libFuzzer target: YAML configs read into the perception and camera config structs (the first
// byte picks the struct).
#include "fuzz_input.hpp"
#include "poseservo/core/camera.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/socket_localizer.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/render/renderer.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  if (size < 1) return 0;
  const std::string yaml(reinterpret_cast<const char*>(data + 1), size - 1);
  const std::string source = "fuzz.yaml";
  fuzz::expectCleanOutcome(
      [&] {
        switch (data[0] % 6) {
          case 0:
            (void)loadConfigFromString<PpfLocalizerConfig>(yaml, source);
            break;
          case 1:
            (void)loadConfigFromString<TrackerConfig>(yaml, source);
            break;
          case 2:
            (void)loadConfigFromString<OltConfig>(yaml, source);
            break;
          case 3:
            (void)loadConfigFromString<SocketLocalizerConfig>(yaml, source);
            break;
          case 4:
            (void)loadConfigFromString<CameraIntrinsics>(yaml, source);
            break;
          default:
            (void)loadConfigFromString<RenderSettings>(yaml, source);
            break;
        }
      },
      source);
  return 0;
}
