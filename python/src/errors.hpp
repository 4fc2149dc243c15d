#pragma once
// A reglab::InputError about an entry of a Python dict (a pipeline given as a
// dict): the parser's place in the rendered YAML becomes the entry's key path.
#include <string>

#include "reglab/errors.hpp"

namespace reglab::python {

class KeyedInputError : public InputError {
 public:
  // `key`: "refiner.icp_point_to_plane.max_iterations", "" for the whole dict
  KeyedInputError(const InputError& e, const std::string& file, std::string key)
      : InputError(e.message(), e.fix(), Location{file}),
        key_(std::move(key)),
        text_(file + (key_.empty() ? "" : " at " + key_) + ": " + e.message() +
              (e.fix().empty() ? "" : "\n  fix: " + e.fix())) {}
  const std::string& key() const { return key_; }
  const char* what() const noexcept override { return text_.c_str(); }

 private:
  std::string key_, text_;
};

}  // namespace reglab::python
