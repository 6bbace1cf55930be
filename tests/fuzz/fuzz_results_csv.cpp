// libFuzzer target: the BOP results CSV reader.
#include "fuzz_input.hpp"
#include "poseservo/dataset/bop.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  const std::string path = fuzz::writeInput(data, size, "results.csv");
  fuzz::expectCleanOutcome([&] { (void)bop::readResults(path); }, path);
  return 0;
}
