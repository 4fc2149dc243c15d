#include "reglab/errors.hpp"

namespace reglab {

std::string Location::str() const {
  if (file.empty()) return {};
  std::string s = file;
  if (line > 0) {
    s += ":" + std::to_string(line);
    if (column > 0) s += ":" + std::to_string(column);
  }
  return s;
}

static std::string compose(const std::string& message, const std::string& fix, const Location& where) {
  std::string s;
  const std::string at = where.str();
  if (!at.empty()) s += at + ": ";
  s += message;
  if (!fix.empty()) s += "\n  fix: " + fix;
  return s;
}

InputError::InputError(const std::string& message, const std::string& fix, Location where)
    : std::runtime_error(compose(message, fix, where)), message_(message), fix_(fix), where_(std::move(where)) {}

}  // namespace reglab
