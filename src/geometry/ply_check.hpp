#pragma once
// A PLY file checked against itself before a mesh reader allocates what it claims.
#include <string>

namespace poseservo::geometry_detail {

/// For a PLY file (first line "ply"), header and body, so that assimp reads what the file holds:
/// - header: at most 64 KiB and a line end after end_header; one format line, before the
///   elements; each element name once; a vertex element with x, y and z before any face element;
///   one property a line, nothing after its name; element counts of at most 2^31 whose entries,
///   at their least size (fixed-size properties in binary, two characters a property in ASCII, one
///   byte an entry without properties), fit in the bytes after the header;
/// - body, walked as assimp reads it: every list count from 0 to what is left (of the file in
///   binary, of the line in ASCII) before assimp reserves it (a face claiming 2^31 - 1 indices asked
///   for 16 GB); in ASCII one entry a line holding exactly its values, each a number assimp reads
///   whole; every declared entry present.
/// Throws InputError naming the file, the header line or the entry, and the value. Other files pass.
void checkPlyFile(const std::string& path);

}  // namespace poseservo::geometry_detail
