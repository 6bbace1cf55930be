#pragma once
// Shared by the BOP readers and writers (bop.cpp: the JSON and CSV files; bop_images.cpp: the
// folders and images): the error every one of them throws.

#include <string>

#include "poseservo/core/error.hpp"

namespace poseservo::bop::bop_detail {

/// Throws InputError naming the file and the field (empty: none) with `message`.
[[noreturn]] inline void fail(const std::string& file, const std::string& field, const std::string& message) {
  throw InputError(SourceLocation{file, -1, field}, message);
}

}  // namespace poseservo::bop::bop_detail
