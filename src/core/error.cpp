#include "poseservo/core/error.hpp"

namespace poseservo {

std::string formatLocation(const SourceLocation& where) {
  std::ostringstream text;
  text << (where.file.empty() ? std::string_view("<input>") : std::string_view(where.file));
  if (where.line >= 0) text << ':' << where.line;
  if (!where.field.empty()) text << ": field '" << where.field << '\'';
  return text.str();
}

InputError::InputError(SourceLocation where, const std::string& message)
    : Error(formatLocation(where) + ": " + message), where_(std::move(where)), detail_(message) {}

}  // namespace poseservo
