// libFuzzer target: the socket localizer's answer decoding: the 20-byte frame header, then the
// JSON header text. Neither may throw on any bytes; a detection that comes out is a rotation of
// a known object with a finite translation.
#include <cmath>
#include <map>

#include "fuzz_input.hpp"
#include "poseservo/perception/socket_localizer.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  namespace sp = socket_protocol;
  if (size < sp::kFrameHeaderBytes) return 0;
  std::uint32_t header_bytes = 0;
  std::uint64_t binary_bytes = 0;
  std::string error;
  const std::uint64_t limit = 1 << 20;
  if (sp::decodeFrameHeader(reinterpret_cast<const char*>(data), limit, header_bytes, binary_bytes, &error)) {
    if (std::uint64_t(header_bytes) + binary_bytes > limit)
      fuzz::finding("frame lengths over the limit passed");
  } else if (error.empty()) {
    fuzz::finding("a refused frame without a reason");
  }
  const std::string header(reinterpret_cast<const char*>(data) + sp::kFrameHeaderBytes,
                           size - sp::kFrameHeaderBytes);
  const std::map<std::string, int> ids{{"box", 1}, {"drill", 2}};
  sp::DecodedAnswer answer;
  try {
    answer = sp::decodeAnswer(header, 7, ids);
  } catch (const std::exception& e) {
    fuzz::finding(std::string("decodeAnswer threw: ") + e.what());
  }
  for (const Detection& d : answer.detections) {
    if (d.obj_id != 1 && d.obj_id != 2) fuzz::finding("a detection of an unknown object");
    if (!d.X_CO.translation().allFinite() || !std::isfinite(d.score)) fuzz::finding("a non-finite detection");
  }
  if (answer.status != SocketStatus::ok && answer.error.empty())
    fuzz::finding("a failed answer without a reason");
  if (answer.error.size() > 200 + 8 && answer.status == SocketStatus::server_error)
    fuzz::finding("a server error text longer than 200 characters");
  return 0;
}
