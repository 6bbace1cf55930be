#pragma once
// A PLY file's header checked against the file before a mesh reader allocates for it.
#include <string>

namespace poseservo::geometry_detail {

/// For a PLY file (first line "ply"): the header must end within 64 KiB, every element count be a
/// number of at most 2^31, and the counts times the least bytes an entry takes (its fixed-size
/// properties in binary, two characters a property in ASCII) fit in the bytes after the header.
/// Throws InputError naming the file, the header line and the counts. Other files pass.
void checkPlyHeader(const std::string& path);

}  // namespace poseservo::geometry_detail
