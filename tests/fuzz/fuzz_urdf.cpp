// libFuzzer target: URDF text parsed, validated and built into a model.
#include "fuzz_input.hpp"
#include "poseservo/robot/description.hpp"
#include "poseservo/robot/model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  const std::string xml(reinterpret_cast<const char*>(data), size);
  fuzz::expectCleanOutcome([&] { (void)robot::buildModel(robot::parseUrdfString(xml, "fuzz.urdf")); },
                           "fuzz.urdf");
  return 0;
}
