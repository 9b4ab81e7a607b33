#pragma once
// JSON readers read the text first and refuse nesting deeper than kMaxJsonDepth
// (host/base/json_depth.hpp says why: nlohmann::json copies and compares recursively), then parse.
#include <istream>
#include <string>
#include <string_view>

namespace ctrlavatar::geometry {

// Throws LoadError(file, "line N", "JSON nests deeper than 512 levels …") for too deep a text.
void check_json_nesting(std::string_view text, const std::string& file);

// The rest of the stream, checked by check_json_nesting.
std::string read_json_text(std::istream& in, const std::string& file);

}  // namespace ctrlavatar::geometry
