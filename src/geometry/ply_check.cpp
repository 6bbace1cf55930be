#include "ply_check.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "poseservo/core/error.hpp"

namespace poseservo::geometry_detail {

namespace {

[[noreturn]] void fail(const std::string& path, int line, const std::string& message) {
  throw InputError(SourceLocation{path, line, {}}, message);
}

enum class Kind { unsigned_int, signed_int, floating };

/// A PLY scalar type: its bytes in a binary file and how its values read.
struct ScalarType {
  int size = 0;  ///< 0: not a PLY type
  Kind kind = Kind::unsigned_int;
};

ScalarType scalarType(const std::string& name) {
  using K = Kind;
  static const std::map<std::string, ScalarType> types{
      {"char", {1, K::signed_int}},    {"uchar", {1, K::unsigned_int}},  {"int8", {1, K::signed_int}},
      {"uint8", {1, K::unsigned_int}}, {"short", {2, K::signed_int}},    {"ushort", {2, K::unsigned_int}},
      {"int16", {2, K::signed_int}},   {"uint16", {2, K::unsigned_int}}, {"int", {4, K::signed_int}},
      {"uint", {4, K::unsigned_int}},  {"int32", {4, K::signed_int}},    {"uint32", {4, K::unsigned_int}},
      {"float", {4, K::floating}},     {"float32", {4, K::floating}},    {"double", {8, K::floating}},
      {"float64", {8, K::floating}}};
  const auto it = types.find(name);
  return it == types.end() ? ScalarType{} : it->second;
}

struct Property {
  std::string name;
  bool list = false;
  std::string type;              ///< the scalar's type, or a list's item type
  std::string count_type;        ///< a list's count type
  int size = 0, count_size = 0;  ///< bytes in a binary file, from the types
  Kind kind = Kind::floating, count_kind = Kind::unsigned_int;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::uint64_t min_bytes = 0;  ///< the least one entry can take (binary, no lists: its size)
  int line = 0;
  std::vector<Property> properties;
  bool has(const std::string& property) const {
    return std::any_of(properties.begin(), properties.end(),
                       [&](const Property& p) { return p.name == property; });
  }
};

struct Layout {
  bool binary = false, big_endian = false;
  std::uint64_t header_bytes = 0;  ///< the body starts here
  int header_lines = 0;
  std::vector<Element> elements;
};

Element parseElement(const std::string& path, int line_no, std::istringstream& words) {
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
  std::string extra;
  if (words >> extra)
    fail(path, line_no, "PLY element line with words after its count: '" + extra.substr(0, 40) + "'");
  e.line = line_no;
  return e;
}

void parseProperty(const std::string& path, int line_no, const std::string& line, std::istringstream& words,
                   bool binary, Element& element) {
  Property p;
  words >> p.type;
  if (p.type == "list") {
    p.list = true;
    words >> p.count_type >> p.type;
  }
  words >> p.name;
  // assimp builds faces from these lists wherever they are; on the vertex element a huge
  // value made it allocate 26 GB (found by fuzz_ply).
  if (p.list && element.name != "face" && element.name != "tristrips")
    fail(path, line_no,
         "PLY list property '" + p.name.substr(0, 40) + "' on element '" + element.name.substr(0, 40) +
             "' (lists belong to face elements)");
  if (p.name.empty() || p.type.empty())
    fail(path, line_no, "PLY property line is incomplete: '" + line.substr(0, 40) + "'");
  std::string extra;
  if (words >> extra)  // a word assimp might read differently: one property a line, nothing after
    fail(path, line_no, "PLY property line with words after its name: '" + line.substr(0, 60) + "'");
  // assimp reads an unknown type as nothing and leaves the coordinate 0: refused instead.
  for (const std::string* t : {&p.type, &p.count_type})
    if (!t->empty() && scalarType(*t).size == 0)
      fail(path, line_no,
           "PLY property '" + p.name.substr(0, 40) + "' has an unknown type '" + t->substr(0, 40) + "'");
  const ScalarType item = scalarType(p.type);
  p.size = item.size, p.kind = item.kind;
  if (p.list) {
    const ScalarType count = scalarType(p.count_type);
    if (count.kind == Kind::floating)
      fail(path, line_no, "PLY list property '" + p.name.substr(0, 40) + "' is counted by a " + p.count_type);
    p.count_size = count.size, p.count_kind = count.kind;
  }
  // At least the count itself (an empty list) or the scalar; in ASCII a digit and a separator.
  element.min_bytes += binary ? std::uint64_t(p.list ? p.count_size : p.size) : 2;
  element.properties.push_back(p);
}

/// Reads and checks the header line by line; `in` is past the first line "ply".
Layout parseHeader(const std::string& path, std::istream& in, std::size_t first_line_bytes) {
  constexpr std::size_t kMaxHeaderBytes = 1 << 16;
  Layout layout;
  layout.header_bytes = first_line_bytes;
  std::string line;
  bool seen_format = false;
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    layout.header_bytes += line.size() + 1;
    if (layout.header_bytes > kMaxHeaderBytes)
      fail(path, line_no, "PLY header longer than 64 KiB (no end_header)");
    const bool crlf = !line.empty() && line.back() == '\r';
    if (crlf) line.pop_back();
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
      // assimp starts a binary body after the "\r" of "\r\n", one byte early.
      if (crlf && layout.binary) fail(path, line_no, "binary PLY whose end_header line ends in \\r\\n");
      if (in.eof()) fail(path, line_no, "PLY end_header ends the file without a line end");
      layout.header_lines = line_no;
      return layout;
    }
    if (keyword == "comment" || keyword == "obj_info" || keyword.empty()) continue;
    if (keyword == "format") {
      std::string format, version, extra;
      words >> format >> version;
      // A second format line sent assimp into a loop when end_header ended the file (fuzz_ply).
      if (seen_format) fail(path, line_no, "PLY header with a second format line");
      seen_format = true;
      if (words >> extra)
        fail(path, line_no, "PLY format line with words after its version: '" + extra.substr(0, 40) + "'");
      if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
        fail(path, line_no,
             "PLY format '" + format.substr(0, 40) +
                 "' (expected ascii, binary_little_endian or binary_big_endian)");
      // The spec puts the format first; the entries' sizes below depend on it.
      if (!layout.elements.empty()) fail(path, line_no, "PLY format line after an element line");
      layout.binary = format != "ascii";
      layout.big_endian = format == "binary_big_endian";
    } else if (keyword == "element") {
      Element element = parseElement(path, line_no, words);
      // A second vertex element made assimp write its vertices past the array sized by the first
      // (found by fuzz_ply; valgrind saw the overflow).
      for (const Element& before : layout.elements)
        if (before.name == element.name)
          fail(path, line_no,
               detail::concat("PLY element '", element.name.substr(0, 40), "' declared twice (first on line ",
                              before.line, ")"));
      layout.elements.push_back(std::move(element));
    } else if (keyword == "property") {
      if (layout.elements.empty()) fail(path, line_no, "PLY property before any element");
      parseProperty(path, line_no, line, words, layout.binary, layout.elements.back());
    } else {
      fail(path, line_no, "PLY header line with an unknown keyword: '" + line.substr(0, 40) + "'");
    }
  }
  fail(path, -1, "PLY header has no end_header");
}

void checkDeclaredSizes(const std::string& path, const Layout& layout, std::uint64_t file_size) {
  // assimp builds faces on the vertices read before them: without a vertex element first, a face
  // element made it reserve gigabytes (found by fuzz_ply).
  const auto vertex = std::find_if(layout.elements.begin(), layout.elements.end(),
                                   [](const Element& e) { return e.name == "vertex"; });
  if (vertex == layout.elements.end()) fail(path, -1, "PLY header declares no vertex element");
  for (auto e = layout.elements.begin(); e != vertex; ++e)
    if (e->name == "face" || e->name == "tristrips")
      fail(path, e->line, "PLY element '" + e->name + "' comes before the vertex element");
  // assimp aborts in its post-processing on vertices without all three coordinates.
  for (const Element& e : layout.elements)
    if (e.name == "vertex")
      for (const char* axis : {"x", "y", "z"})
        if (!e.has(axis))
          fail(path, e.line, std::string("PLY vertex element has no '") + axis + "' property");
  const std::uint64_t body = file_size < layout.header_bytes ? 0 : file_size - layout.header_bytes;
  std::uint64_t needed = 0;
  for (const Element& e : layout.elements) {
    // An entry without properties still reserves memory in assimp: one byte each.
    needed += e.count * std::max<std::uint64_t>(e.min_bytes, 1);
    if (needed > body)
      fail(path, e.line,
           "PLY header declares " + std::to_string(e.count) + " '" + e.name + "' entries, at least " +
               std::to_string(needed) + " bytes with those before, but the file has " + std::to_string(body) +
               " bytes after its header");
  }
}

/// Whether `token` is a number that assimp's parser reads whole (fast_atoreal_move for floats,
/// strtol10 / strtoul10 for integers): a value it reads only in part would shift every later value
/// of the line, and a list's count could come from a coordinate.
bool wholeValue(std::string_view token, Kind kind) {
  std::size_t k = 0;
  const auto digits = [&] {
    const std::size_t start = k;
    while (k < token.size() && token[k] >= '0' && token[k] <= '9') ++k;
    return k > start;
  };
  if (kind != Kind::unsigned_int && k < token.size() && (token[k] == '-' || token[k] == '+')) ++k;
  if (kind != Kind::floating) return digits() && k == token.size();
  if (k < token.size() && (token[k] == 'n' || token[k] == 'N' || token[k] == 'i' || token[k] == 'I')) {
    std::string rest(token.substr(k));
    for (char& c : rest) c = char(std::tolower(static_cast<unsigned char>(c)));
    return rest == "nan" || rest == "inf" || rest == "infinity";
  }
  const bool integer_part = digits();
  if (k < token.size() && (token[k] == '.' || token[k] == ',')) {
    ++k;
    if (!digits()) return false;
  } else if (!integer_part) {
    return false;
  }
  if (k < token.size() && (token[k] == 'e' || token[k] == 'E')) {
    ++k;
    if (k < token.size() && (token[k] == '-' || token[k] == '+')) ++k;
    if (!digits()) return false;
  }
  return k == token.size();
}

/// Walks the body (the file in memory, `data`) entry by entry as assimp reads it, checking each
/// list's count before assimp reserves it. Binary: values of fixed size, so the walk is exact.
/// ASCII: assimp reads one entry per line and stops at the first value it cannot read whole; the
/// walk asks every line to hold exactly its entry's values, each one whole, so that both agree.
class BodyWalker {
 public:
  BodyWalker(const std::string& path, const Layout& layout, const std::string& data, int header_lines)
      : path_(path), layout_(layout), data_(data), pos_(layout.header_bytes), line_no_(header_lines) {}

  void walk() {
    for (const Element& e : layout_.elements) {
      const bool has_list =
          std::any_of(e.properties.begin(), e.properties.end(), [](const Property& p) { return p.list; });
      if (layout_.binary && !has_list) {  // fixed size, checked against the file already
        pos_ += e.count * e.min_bytes;    // without lists, the least an entry takes is its size
        continue;
      }
      for (std::uint64_t entry = 0; entry < e.count; ++entry) {
        if (layout_.binary)
          binaryEntry(e, entry);
        else
          asciiEntry(e, entry);
      }
    }
  }

 private:
  void binaryEntry(const Element& e, std::uint64_t entry) {
    for (const Property& p : e.properties) {
      std::uint64_t items = 1;
      if (p.list) {
        const long long n = binaryCount(e, entry, p);
        const std::uint64_t left = data_.size() - std::min<std::uint64_t>(pos_, data_.size());
        const std::uint64_t can_hold = left / std::uint64_t(p.size);
        if (n < 0 || std::uint64_t(n) > can_hold)
          failAt(-1, e, entry,
                 detail::concat(
                     "list '", p.name, "' claims ", n, " items; the ", left, " bytes left in the file hold ",
                     n < 0 ? std::string("no negative count") : detail::concat("at most ", can_hold)));
        items = std::uint64_t(n);
      }
      pos_ += items * std::uint64_t(p.size);
      if (pos_ > data_.size()) endsEarly(-1, e, entry, p.name);
    }
  }

  long long binaryCount(const Element& e, std::uint64_t entry, const Property& p) {
    const std::size_t size = std::size_t(p.count_size);
    if (pos_ + size > data_.size()) endsEarly(-1, e, entry, p.name);
    unsigned char bytes[4] = {0, 0, 0, 0};
    std::memcpy(bytes, data_.data() + pos_, size);
    pos_ += size;
    std::uint64_t value = 0;
    for (std::size_t k = 0; k < size; ++k)
      value |= std::uint64_t(bytes[layout_.big_endian ? size - 1 - k : k]) << (8 * k);
    const std::uint64_t sign_bit = std::uint64_t(1) << (8 * size - 1);
    if (p.count_kind == Kind::signed_int && (value & sign_bit))
      return static_cast<long long>(value) - static_cast<long long>(sign_bit << 1);
    return static_cast<long long>(value);
  }

  void asciiEntry(const Element& e, std::uint64_t entry) {
    if (pos_ >= data_.size()) endsEarly(line_no_ + 1, e, entry, "");
    const std::vector<std::string_view>& values = nextLine(e, entry);
    if (e.properties.empty()) return;  // assimp skips the line
    std::size_t k = 0;
    for (const Property& p : e.properties) {
      if (k >= values.size()) endsEarly(line_no_, e, entry, p.name);
      std::uint64_t items = 1;
      if (p.list) {
        const std::string count(values[k++].substr(0, 40));
        if (!wholeValue(count, p.count_kind))
          failAt(line_no_, e, entry,
                 "list '" + p.name + "' count '" + count + "' is not a whole number from 0 (" + p.count_type +
                     ")");
        const std::string digits = count[0] == '+' || count[0] == '-' ? count.substr(1) : count;
        const bool negative = count[0] == '-' && digits.find_first_not_of('0') != std::string::npos;
        // Nine digits at most: assimp's 32-bit count does not wrap round.
        if (negative || digits.size() > 9 || (items = std::stoull(digits)) > values.size() - k)
          failAt(line_no_, e, entry,
                 detail::concat("list '", p.name, "' claims ", count, " items; the line holds ",
                                values.size() - k));
      }
      for (std::uint64_t i = 0; i < items; ++i, ++k)
        if (!wholeValue(values[k], p.kind))
          failAt(line_no_, e, entry,
                 "value '" + std::string(values[k].substr(0, 40)) + "' of " + p.type + " property '" +
                     p.name + "' is not a number");
    }
    if (k != values.size())
      failAt(line_no_, e, entry,
             detail::concat("the line holds ", values.size(), " values; the header's properties take ", k));
  }

  /// The next line's values, split at spaces and tabs; a line ends in "\n" or "\r\n".
  const std::vector<std::string_view>& nextLine(const Element& e, std::uint64_t entry) {
    ++line_no_;
    values_.clear();
    std::size_t start = pos_;
    const auto endValue = [&] {
      if (pos_ > start) values_.push_back(std::string_view(data_).substr(start, pos_ - start));
      start = pos_ + 1;
    };
    for (; pos_ < data_.size() && data_[pos_] != '\n'; ++pos_) {
      const char c = data_[pos_];
      if (c == ' ' || c == '\t' || (c == '\r' && pos_ + 1 < data_.size() && data_[pos_ + 1] == '\n')) {
        endValue();
      } else if (static_cast<unsigned char>(c) < 0x20) {
        // assimp ends a line at \r, \f and \0 too, and then skips up to the next \n.
        failAt(line_no_, e, entry, detail::concat("control character ", int(c), " in the line"));
      }
    }
    endValue();
    ++pos_;  // the '\n'
    if (values_.empty() && !e.properties.empty()) failAt(line_no_, e, entry, "empty line");
    return values_;
  }

  [[noreturn]] void endsEarly(int line, const Element& e, std::uint64_t entry, const std::string& property) {
    failAt(
        line, e, entry,
        (property.empty() ? std::string("the file ends") : "the data ends in property '" + property + "'") +
            " (the header declares " + std::to_string(e.count) + " entries)");
  }

  [[noreturn]] void failAt(int line, const Element& e, std::uint64_t entry, const std::string& message) {
    fail(
        path_, line,
        detail::concat("PLY element '", e.name, "' (header line ", e.line, ") entry ", entry, ": ", message));
  }

  const std::string& path_;
  const Layout& layout_;
  const std::string& data_;
  std::uint64_t pos_;
  int line_no_;                           ///< the file's line last read (ASCII)
  std::vector<std::string_view> values_;  ///< that line's values
};

}  // namespace

void checkPlyFile(const std::string& path) {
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
  const Layout layout = parseHeader(path, in, line.size() + 1);
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) fail(path, -1, "cannot read the file's size: " + ec.message());
  checkDeclaredSizes(path, layout, file_size);
  // The whole file, as assimp reads it too; its size is the file's, not a claim.
  std::string data(file_size, '\0');
  in.clear();
  in.seekg(0);
  in.read(data.data(), std::streamsize(file_size));
  data.resize(std::size_t(in.gcount()));
  BodyWalker(path, layout, data, layout.header_lines).walk();
}

}  // namespace poseservo::geometry_detail
