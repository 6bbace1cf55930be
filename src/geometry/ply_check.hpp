#pragma once
// A PLY file checked against itself before a mesh reader allocates what it claims.
#include <string>

namespace poseservo::geometry_detail {

/// For a PLY file (first line "ply"), header and body:
/// - the header must end within 64 KiB (and a line end after end_header), hold one format line
///   before the elements, each element name once, a vertex element before any face element, one
///   property a line with nothing after its name, every element count be a number of at most 2^31, and the
///   counts times the least bytes an entry takes (its fixed-size properties in binary, two
///   characters a property in ASCII, one byte for an entry without properties) fit in the bytes
///   after the header;
/// - in the body, every list's count must be a whole number from 0 to what the bytes left in the
///   file can hold (assimp reserves the count before it reads the items: a face claiming 2^31 - 1
///   indices asked for 16 GB), and every entry the header declares must be there.
/// Throws InputError naming the file, the header line or the entry, and the value. Other files pass.
void checkPlyFile(const std::string& path);

}  // namespace poseservo::geometry_detail
