#include "geometry/io/json_text.hpp"

#include <iterator>

#include "geometry/io/load_error.hpp"
#include "host/base/json_depth.hpp"

namespace ctrlavatar::geometry {

void check_json_nesting(std::string_view text, const std::string& file) {
  const JsonNesting n = scan_json_nesting(text);
  if (n.too_deep())
    throw LoadError(file, "line " + std::to_string(n.line),
                    "JSON nests deeper than " + std::to_string(kMaxJsonDepth) +
                        " levels of arrays and objects (not a ctrlavatar file)");
}

std::string read_json_text(std::istream& in, const std::string& file) {
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  check_json_nesting(text, file);
  return text;
}

}  // namespace ctrlavatar::geometry
