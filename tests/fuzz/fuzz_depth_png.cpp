// libFuzzer target: 16-bit depth PNGs (BOP's depth images), read with a depth scale of 0.1 mm.
#include "fuzz_input.hpp"
#include "poseservo/dataset/bop.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  const std::string path = fuzz::writeInput(data, size, "depth.png");
  fuzz::expectCleanOutcome([&] { (void)bop::readDepthPng(path, 0.1); }, path);
  return 0;
}
