#include "host/base/json_depth.hpp"

namespace ctrlavatar {

JsonNesting scan_json_nesting(std::string_view text, size_t limit) {
  JsonNesting r;
  size_t depth = 0;
  size_t line = 1;
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') ++line;
    if (in_string) {
      if (c == '\\') {
        ++i;  // the escaped character cannot end the string
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > r.depth) r.depth = depth;
      if (depth > limit) {
        r.line = line;
        return r;
      }
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return r;
}

}  // namespace ctrlavatar
