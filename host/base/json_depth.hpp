#pragma once
// How deep a JSON text nests, found before it is parsed. nlohmann::json parses and destroys
// without recursion, but copying, comparing and printing a value recurse once per level (and so
// does tinygltf's conversion of glTF extras): a 1 MB file of 10⁵ nested '[' parses and then
// overflows the stack. Readers scan the text first and refuse more than kMaxJsonDepth levels;
// no real pose, subject, binding, config or glTF file nests more than ~10.
#include <cstddef>
#include <string_view>

namespace ctrlavatar {

constexpr size_t kMaxJsonDepth = 512;

struct JsonNesting {
  size_t depth = 0;  // deepest nesting of '[' and '{' seen (at most limit + 1: the scan stops there)
  size_t line = 0;   // 1-based line where the nesting first passed the limit; 0 when it did not
  bool too_deep() const { return line != 0; }
};

// Counts '[' and '{' outside strings (escapes included); stops at the first level beyond `limit`.
// Malformed text is scanned as well as it goes: the parser reports what is wrong with it.
JsonNesting scan_json_nesting(std::string_view text, size_t limit = kMaxJsonDepth);

}  // namespace ctrlavatar
