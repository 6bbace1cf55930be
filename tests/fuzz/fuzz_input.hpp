#pragma once
// Shared by the fuzz targets: the input as a file (the readers take paths, as users give them),
// and the contract every reader keeps on any bytes: it returns, or throws a poseservo::Error
// whose message names the input. Anything else (another exception type, an empty message, a
// message without the file) aborts, so libFuzzer reports it as a finding.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>

#include "poseservo/core/error.hpp"

namespace poseservo::fuzz {

// A file in the temporary folder, one per process (libFuzzer's -jobs run several), rewritten for
// every input.
inline std::string writeInput(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const char* dir = std::getenv("TMPDIR");
  const std::string path =
      std::string(dir && *dir ? dir : "/tmp") + "/poseservo_fuzz_" + std::to_string(::getpid()) + "_" + name;
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what.c_str());
  std::abort();
}

// Runs `read`; a poseservo::Error must name `culprit` (a path or a field) when it is not empty.
template <class Read>
void expectCleanOutcome(Read&& read, const std::string& culprit) {
  try {
    read();
  } catch (const Error& e) {
    const std::string message = e.what();
    if (message.empty()) finding("an error without a message");
    if (!culprit.empty() && message.find(culprit) == std::string::npos)
      finding("the error does not name '" + culprit + "': " + message);
  } catch (const std::exception& e) {
    finding(std::string("not a poseservo::Error: ") + e.what());
  }
}

}  // namespace poseservo::fuzz
