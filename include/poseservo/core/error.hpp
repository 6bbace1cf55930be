#pragma once
/// Exceptions thrown at API boundaries. Each message says what went wrong, where (file, line,
/// field) and with which value, so that a user can fix the input without reading the code.

#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace poseservo {

/// Base of every poseservo exception.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A caller passed a value that breaks a documented precondition (NaN pose, negative focal length).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

/// A long computation stopped because its caller asked it to (a cancel callback returned true,
/// e.g. after Ctrl-C); nothing it would have returned exists.
class Cancelled : public Error {
 public:
  using Error::Error;
};

/// Where in an input an error was found. Empty fields and line < 0 are left out of messages.
struct SourceLocation {
  std::string file;   ///< file name, or a description such as "<string>"
  int line = -1;      ///< 1-based line, -1 if unknown
  std::string field;  ///< dotted key path or column name
};

/// An input file (URDF, mesh, JSON, CSV, YAML, image) is missing or malformed.
class InputError : public Error {
 public:
  InputError(SourceLocation where, const std::string& message);
  const SourceLocation& where() const noexcept { return where_; }
  /// The message without the location prefix.
  const std::string& detail() const noexcept { return detail_; }

 private:
  SourceLocation where_;
  std::string detail_;
};

/// Formats "file:line: field 'x': message" (skipping unknown parts).
std::string formatLocation(const SourceLocation& where);

namespace detail {
template <class... Args>
std::string concat(const Args&... args) {
  std::ostringstream out;
  out.precision(17);
  (out << ... << args);
  return out.str();
}
}  // namespace detail

/// Throws InvalidArgument with the concatenated message parts when `condition` is false.
template <class... Args>
void require(bool condition, const Args&... message) {
  if (!condition) throw InvalidArgument(detail::concat(message...));
}

}  // namespace poseservo
