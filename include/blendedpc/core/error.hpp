#pragma once
// Errors the library raises. Every message names the file (or other subject),
// the field, and what was expected, so the CLI can print
//   blendedpc: error: <subject>: <what was expected>
// and pick the exit code: InputError -> 2 (bad usage or input), Error -> 1.
#include <stdexcept>
#include <string>

namespace bpc {

// A runtime failure (exit 1).
class Error : public std::runtime_error {
 public:
  Error(std::string subject, std::string what)
      : std::runtime_error(subject.empty() ? what : subject + ": " + what),
        subject_(std::move(subject)) {}
  const std::string& subject() const { return subject_; }

 private:
  std::string subject_;
};

// Bad input: a malformed file, a wrong shape, an invalid option (exit 2).
class InputError : public Error {
 public:
  using Error::Error;
};

}  // namespace bpc
