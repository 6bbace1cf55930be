#pragma once
// The generated hostile-input suite (docs/RELIABILITY.md): each case is a file's bytes, the reader
// a tool would give it to, and what the error must name. Every case must be refused with an
// InputError that names the file and, where the input has one, the line or the field; none may be
// accepted, crash or hang.
#include <functional>
#include <string>
#include <vector>

namespace poseservo::hostile {

struct HostileCase {
  std::string input_class;  ///< "scene_gt.json", "results CSV", "URDF", ... (for the tally)
  std::string file_name;    ///< the name the file is written under
  std::string bytes;        ///< its contents
  /// Reads the file at the given path as the tools do.
  std::function<void(const std::string& path)> read;
  std::string field;                  ///< the field or column the error must name ("" = any)
  std::vector<std::string> expected;  ///< further substrings of the message
  int line = 0;                       ///< the line the error must name (0 = not checked)
};

/// BOP JSON files: every field of a valid file replaced by values of the wrong type, range or
/// shape, and keys that are not ids.
std::vector<HostileCase> bopJsonCases();
/// Results CSV rows with one bad cell each.
std::vector<HostileCase> resultsCsvCases();
/// YAML configs with one bad field each, oversized and over-nested files.
std::vector<HostileCase> yamlConfigCases();
/// URDF files with one bad attribute or element each.
std::vector<HostileCase> urdfCases();
/// PLY meshes with a bad header or body.
std::vector<HostileCase> plyCases();
/// Depth and colour images that are not what camera.json and the format promise.
std::vector<HostileCase> imageCases();

}  // namespace poseservo::hostile
