#pragma once
// Every OpenCL failure becomes an exception that names the call, the error code by name and the
// object involved (kernel, buffer, program), so a log line alone says what went wrong.
#include <CL/cl.h>

#include <stdexcept>
#include <string>

namespace ctrlavatar::ocl {

// "CL_OUT_OF_RESOURCES" for -5, "CL_UNKNOWN_ERROR(-1234)" for codes no header names.
std::string error_name(cl_int code);

class Error : public std::runtime_error {
 public:
  Error(std::string call, cl_int code, std::string subject);
  // A failure of our own checks (size mismatch, bad argument) rather than of an OpenCL call.
  explicit Error(const std::string& message);
  const std::string& call() const { return call_; }
  cl_int code() const { return code_; }

 private:
  std::string call_;
  cl_int code_ = CL_SUCCESS;
};

// clBuildProgram failed: the message carries the full build log.
class BuildError : public Error {
 public:
  BuildError(cl_int code, const std::string& program, const std::string& options, std::string log);
  const std::string& log() const { return log_; }

 private:
  std::string log_;
};

inline void check(cl_int code, const char* call, const std::string& subject = {}) {
  if (code != CL_SUCCESS) throw Error(call, code, subject);
}

}  // namespace ctrlavatar::ocl
