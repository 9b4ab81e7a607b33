#pragma once
// The error types of ctrlavatar, one per kind of fault (docs/architecture.md, "Errors"):
// - ArgumentError (here): a caller passed something wrong — a tensor of the wrong shape, a size out
//   of range, an unknown name, an environment variable that does not parse, a call out of order.
//   It derives from std::invalid_argument, so generic catch sites keep working.
// - ocl::Error (host/ocl/cl_error.hpp): an OpenCL or CLBlast call failed.
// - geometry::LoadError (geometry/io/load_error.hpp): a file is unreadable or malformed; its
//   message is "FILE: FIELD: problem".
#include <stdexcept>
#include <string>

namespace ctrlavatar {

class ArgumentError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace ctrlavatar
