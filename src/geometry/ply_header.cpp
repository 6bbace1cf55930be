#include "ply_header.hpp"

#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "poseservo/core/error.hpp"

namespace poseservo::geometry_detail {

namespace {

[[noreturn]] void fail(const std::string& path, int line, const std::string& message) {
  throw InputError(SourceLocation{path, line, {}}, message);
}

/// Bytes of one PLY scalar type in a binary file (0: unknown).
int binarySize(const std::string& type) {
  static const std::map<std::string, int> sizes{{"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},
                                                {"short", 2}, {"ushort", 2},  {"int16", 2},  {"uint16", 2},
                                                {"int", 4},   {"uint", 4},    {"int32", 4},  {"uint32", 4},
                                                {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(type);
  return it == sizes.end() ? 0 : it->second;
}

}  // namespace

void checkPlyHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, -1, "cannot open file");
  std::string line;
  std::getline(in, line);
  // assimp reads a file as PLY when it is named .ply or starts with "ply"; such a file whose first
  // line is not exactly "ply" sent assimp's parser into a loop (found by fuzz_ply).
  std::string extension = std::filesystem::path(path).extension().string();
  for (char& c : extension) c = char(std::tolower(static_cast<unsigned char>(c)));
  const bool plain_ply = line == "ply" || line == "ply\r";
  if (!plain_ply && (extension == ".ply" || line.rfind("ply", 0) == 0))
    fail(path, 1, "not a PLY file: the first line must be 'ply', got '" + line.substr(0, 40) + "'");
  if (!plain_ply) return;  // another format: assimp decides
  constexpr std::size_t kMaxHeaderBytes = 1 << 16;
  std::size_t header_bytes = line.size() + 1;
  bool binary = false, ended = false;
  struct Element {
    std::string name;
    std::uint64_t count = 0;
    std::uint64_t min_bytes = 0;  ///< the least one element can take
    int line = 0;
    std::set<std::string> properties;
  };
  std::vector<Element> elements;
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    header_bytes += line.size() + 1;
    if (header_bytes > kMaxHeaderBytes) fail(path, line_no, "PLY header longer than 64 KiB (no end_header)");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    // Only spaces separate words for assimp's tokeniser: a vertical tab after end_header made it
    // search the body for the header's end for ever (found by fuzz_ply).
    for (const char c : line)
      if (static_cast<unsigned char>(c) < 0x20 && c != '\t')
        fail(path, line_no, detail::concat("PLY header line with control character ", int(c)));
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "end_header") {
      if (line.find_first_not_of(" \t", line.find("end_header") + 10) != std::string::npos)
        fail(path, line_no, "PLY end_header must end its line");
      ended = true;
      break;
    }
    if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) continue;
    if (keyword != "format" && keyword != "element" && keyword != "property")
      fail(path, line_no, "PLY header line with an unknown keyword: '" + line.substr(0, 40) + "'");
    if (keyword == "property" && elements.empty()) fail(path, line_no, "PLY property before any element");
    if (keyword == "format") {
      std::string format;
      words >> format;
      if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
        fail(path, line_no,
             "PLY format '" + format.substr(0, 40) +
                 "' (expected ascii, binary_little_endian or binary_big_endian)");
      binary = format != "ascii";
    } else if (keyword == "element") {
      Element e;
      std::string count;
      words >> e.name >> count;
      // A name is a word that starts with a letter: assimp read the leading digits of
      // '6666...vertex' as a count and allocated 64 GB (found by fuzz_ply).
      if (e.name.empty() || !(std::isalpha(static_cast<unsigned char>(e.name[0])) || e.name[0] == '_'))
        fail(path, line_no, "PLY element name '" + e.name.substr(0, 40) + "' does not start with a letter");
      try {
        std::size_t used = 0;
        if (count.empty() || count[0] == '-') throw std::invalid_argument("negative");
        e.count = std::stoull(count, &used);
        if (used != count.size()) throw std::invalid_argument("trailing");
      } catch (const std::exception&) {
        fail(path, line_no, "PLY element '" + e.name + "' has no valid count: '" + count.substr(0, 40) + "'");
      }
      if (e.count > (std::uint64_t(1) << 31))
        fail(path, line_no, "PLY element '" + e.name + "' declares " + count + " entries (at most 2^31)");
      e.line = line_no;
      elements.push_back(e);
    } else if (keyword == "property" && !elements.empty()) {
      std::string type;
      words >> type;
      std::string count_type, item_type, name;
      if (type == "list") words >> count_type >> item_type;
      words >> name;
      // assimp builds faces from these lists wherever they are; on the vertex element a huge
      // value made it allocate 26 GB (found by fuzz_ply).
      if (type == "list" && elements.back().name != "face" && elements.back().name != "tristrips")
        fail(path, line_no,
             "PLY list property '" + name.substr(0, 40) + "' on element '" +
                 elements.back().name.substr(0, 40) + "' (lists belong to face elements)");
      if (name.empty() || (type == "list" && item_type.empty()))
        fail(path, line_no, "PLY property line is incomplete: '" + line.substr(0, 40) + "'");
      elements.back().properties.insert(name);
      // assimp reads an unknown type as nothing and leaves the coordinate 0: refused instead.
      for (const std::string* t : {&type, &count_type, &item_type})
        if (!t->empty() && *t != "list" && binarySize(*t) == 0)
          fail(path, line_no,
               "PLY property '" + name.substr(0, 40) + "' has an unknown type '" + t->substr(0, 40) + "'");
      if (type == "list") {
        // At least the count itself (an empty list); in ASCII a digit and a separator.
        elements.back().min_bytes += binary ? std::uint64_t(std::max(1, binarySize(count_type))) : 2;
      } else {
        elements.back().min_bytes += binary ? std::uint64_t(std::max(1, binarySize(type))) : 2;
      }
    }
  }
  if (!ended) fail(path, -1, "PLY header has no end_header");
  // assimp aborts in its post-processing on vertices without all three coordinates.
  for (const Element& e : elements)
    if (e.name == "vertex")
      for (const char* axis : {"x", "y", "z"})
        if (!e.properties.count(axis))
          fail(path, e.line, std::string("PLY vertex element has no '") + axis + "' property");
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  const std::uint64_t body = ec || file_size < header_bytes ? 0 : file_size - header_bytes;
  std::uint64_t needed = 0;
  for (const Element& e : elements) {
    needed += e.count * e.min_bytes;
    if (needed > body)
      fail(path, e.line,
           "PLY header declares " + std::to_string(e.count) + " '" + e.name + "' entries, at least " +
               std::to_string(needed) + " bytes with those before, but the file has " + std::to_string(body) +
               " bytes after its header");
  }
}

}  // namespace poseservo::geometry_detail
