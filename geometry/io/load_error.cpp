#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

namespace {
std::string compose(const std::string& file, const std::string& field, const std::string& problem) {
  std::string msg = file.empty() ? std::string("<memory>") : file;
  if (!field.empty()) msg += ": " + field;
  return msg + ": " + problem;
}
}  // namespace

LoadError::LoadError(std::string file, std::string field, const std::string& problem)
    : std::runtime_error(compose(file, field, problem)), file_(std::move(file)), field_(std::move(field)) {}

}  // namespace ctrlavatar::geometry
