#pragma once
// Every loader failure names the file and the field it was reading, so one log line says what is
// wrong and where: "smplx_neutral.npz: shapedirs: expected 3 dimensions, got 2".
#include <stdexcept>
#include <string>

namespace ctrlavatar::geometry {

class LoadError : public std::runtime_error {
 public:
  LoadError(std::string file, std::string field, const std::string& problem);
  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }

 private:
  std::string file_;
  std::string field_;
};

}  // namespace ctrlavatar::geometry
