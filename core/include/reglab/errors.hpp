#pragma once
#include <stdexcept>
#include <string>

namespace reglab {

// Where in an input (YAML file, argument, data file) a problem was found.
struct Location {
  std::string file;
  int line = 0;    // 1-based, 0 = unknown
  int column = 0;  // 1-based, 0 = unknown
  std::string str() const;
};

// Bad input: a file, an argument, a YAML value, a parameter. The CLI prints
// what() and exits with code 2. The message says what is wrong and how to fix it.
class InputError : public std::runtime_error {
 public:
  InputError(const std::string& message, const std::string& fix = {}, Location where = {});
  const Location& where() const { return where_; }
  const std::string& message() const { return message_; }
  const std::string& fix() const { return fix_; }

 private:
  std::string message_, fix_;
  Location where_;
};

// An algorithm could not run on valid input in a way that is not a result
// (e.g. a library failure). Exit code 1.
class RuntimeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace reglab
