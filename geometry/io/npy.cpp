#include "geometry/io/npy.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>

#include "geometry/io/load_error.hpp"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the .npy reader assumes a little-endian host");

namespace ctrlavatar::geometry {

namespace {

// A tiny reader for the Python literal numpy writes as the header: a dict of str keys whose values
// are str, bool or a tuple of ints. Anything else is rejected.
class HeaderParser {
 public:
  HeaderParser(std::string text, const std::string& file, const std::string& field)
      : s_(std::move(text)), file_(file), field_(field) {}

  struct Value {
    enum { Str, Bool, Tuple } type;
    std::string str;
    bool boolean = false;
    std::vector<size_t> tuple;
  };

  std::vector<std::pair<std::string, Value>> parse_dict() {
    std::vector<std::pair<std::string, Value>> out;
    expect('{');
    while (true) {
      skip_ws();
      if (peek() == '}') break;
      std::string key = parse_string();
      expect(':');
      skip_ws();
      out.emplace_back(key, parse_value());
      skip_ws();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() != '}') fail("expected ',' or '}' at offset " + std::to_string(pos_));
    }
    ++pos_;
    skip_ws();
    if (pos_ != s_.size()) fail("unexpected text after the header dict");
    return out;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw LoadError(file_, field_, "malformed .npy header (" + what + "): " + s_);
  }
  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  void skip_ws() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  void expect(char c) {
    skip_ws();
    if (peek() != c) fail(std::string("expected '") + c + "' at offset " + std::to_string(pos_));
    ++pos_;
  }
  std::string parse_string() {
    skip_ws();
    const char quote = peek();
    if (quote != '\'' && quote != '"') fail("expected a quoted string at offset " + std::to_string(pos_));
    const size_t end = s_.find(quote, pos_ + 1);
    if (end == std::string::npos) fail("unterminated string");
    std::string out = s_.substr(pos_ + 1, end - pos_ - 1);
    pos_ = end + 1;
    return out;
  }
  Value parse_value() {
    Value v{Value::Str, {}, false, {}};
    if (peek() == '\'' || peek() == '"') {
      v.str = parse_string();
    } else if (s_.compare(pos_, 4, "True") == 0) {
      v.type = Value::Bool;
      v.boolean = true;
      pos_ += 4;
    } else if (s_.compare(pos_, 5, "False") == 0) {
      v.type = Value::Bool;
      pos_ += 5;
    } else if (peek() == '(') {
      v.type = Value::Tuple;
      ++pos_;
      while (true) {
        skip_ws();
        if (peek() == ')') break;
        if (!std::isdigit(static_cast<unsigned char>(peek())))
          fail("a shape entry is not a non-negative integer");
        size_t n = 0;
        while (std::isdigit(static_cast<unsigned char>(peek()))) {
          n = n * 10 + static_cast<size_t>(peek() - '0');
          if (n > (size_t(1) << 48)) fail("a shape entry is too large");
          ++pos_;
        }
        v.tuple.push_back(n);
        skip_ws();
        if (peek() == ',') {
          ++pos_;
        } else if (peek() != ')') {
          fail("expected ',' or ')' in the shape");
        }
      }
      ++pos_;
    } else {
      fail("unsupported value at offset " + std::to_string(pos_) + " (a structured dtype?)");
    }
    return v;
  }

  std::string s_;
  size_t pos_ = 0;
  const std::string& file_;
  const std::string& field_;
};

struct Dtype {
  NpyKind kind;
  size_t size;
  bool swap;  // stored big-endian
};

Dtype parse_descr(const std::string& d, const std::string& file, const std::string& field) {
  auto bad = [&]() -> LoadError { return LoadError(file, field, "unsupported dtype '" + d + "'"); };
  if (d.size() < 2) throw bad();
  const char order = d[0];
  if (order != '<' && order != '>' && order != '|' && order != '=') throw bad();
  const char k = d[1];
  if (k == 'O') {
    if (order != '|') throw bad();
    return {NpyKind::Object, 0, false};
  }
  const std::string digits = d.substr(2);
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(),
                                     [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
    throw bad();
  const size_t size = std::stoul(digits);
  NpyKind kind;
  switch (k) {
    case 'f':
      if (size != 4 && size != 8) throw bad();
      kind = NpyKind::Float;
      break;
    case 'i':
    case 'u':
      if (size != 1 && size != 2 && size != 4 && size != 8) throw bad();
      kind = k == 'i' ? NpyKind::SignedInt : NpyKind::UnsignedInt;
      break;
    case 'b':
      if (size != 1) throw bad();
      kind = NpyKind::Bool;
      break;
    default:
      throw bad();
  }
  // numpy writes '|' only for single-byte types; a multi-byte type needs an explicit order.
  if (order == '|' && size != 1) throw bad();
  return {kind, size, order == '>' && size > 1};
}

}  // namespace

size_t NpyArray::size() const {
  size_t n = 1;
  for (size_t s : shape) n *= s;
  return n;
}

std::string NpyArray::shape_string() const {
  std::string out = "(";
  for (size_t i = 0; i < shape.size(); ++i) out += (i ? ", " : "") + std::to_string(shape[i]);
  return out + (shape.size() == 1 ? ",)" : ")");
}

double NpyArray::flat(size_t i) const {
  size_t offset = i;
  if (fortran_order && shape.size() > 1) {
    // Split the C-order index into per-axis indices, then recombine with Fortran strides.
    offset = 0;
    size_t stride_f = 1;
    std::vector<size_t> idx(shape.size());
    for (size_t a = shape.size(); a-- > 0;) {
      idx[a] = i % shape[a];
      i /= shape[a];
    }
    for (size_t a = 0; a < shape.size(); ++a) {
      offset += idx[a] * stride_f;
      stride_f *= shape[a];
    }
  }
  const uint8_t* p = bytes.data() + offset * item_size;
  switch (kind) {
    case NpyKind::Float:
      if (item_size == 4) {
        float f;
        std::memcpy(&f, p, 4);
        return f;
      } else {
        double f;
        std::memcpy(&f, p, 8);
        return f;
      }
    case NpyKind::SignedInt: {
      int64_t v = 0;
      switch (item_size) {
        case 1: {
          int8_t x;
          std::memcpy(&x, p, 1);
          v = x;
          break;
        }
        case 2: {
          int16_t x;
          std::memcpy(&x, p, 2);
          v = x;
          break;
        }
        case 4: {
          int32_t x;
          std::memcpy(&x, p, 4);
          v = x;
          break;
        }
        default:
          std::memcpy(&v, p, 8);
      }
      return static_cast<double>(v);
    }
    case NpyKind::UnsignedInt:
    case NpyKind::Bool: {
      uint64_t v = 0;
      switch (item_size) {
        case 1:
          v = *p;
          break;
        case 2: {
          uint16_t x;
          std::memcpy(&x, p, 2);
          v = x;
          break;
        }
        case 4: {
          uint32_t x;
          std::memcpy(&x, p, 4);
          v = x;
          break;
        }
        default:
          std::memcpy(&v, p, 8);
      }
      return static_cast<double>(v);
    }
    case NpyKind::Object:
      break;
  }
  require_numeric();
  return 0.0;
}

std::vector<double> NpyArray::to_doubles() const {
  require_numeric();
  std::vector<double> out(size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = flat(i);
  return out;
}

void NpyArray::require_numeric() const {
  if (is_object())
    throw LoadError(
        file, field,
        "holds pickled Python objects (dtype '|O'), which are not read; a numeric array is needed here");
}

void NpyArray::require_shape(const std::vector<long>& expected) const {
  bool ok = expected.size() == shape.size();
  for (size_t i = 0; ok && i < expected.size(); ++i)
    ok = expected[i] < 0 || static_cast<size_t>(expected[i]) == shape[i];
  if (ok) return;
  std::string want = "(";
  for (size_t i = 0; i < expected.size(); ++i)
    want += (i ? ", " : "") + (expected[i] < 0 ? std::string("any") : std::to_string(expected[i]));
  want += expected.size() == 1 ? ",)" : ")";
  throw LoadError(file, field, "expected shape " + want + ", got " + shape_string());
}

void NpyArray::require_finite() const {
  require_numeric();
  if (kind != NpyKind::Float) return;
  const size_t n = size();
  for (size_t i = 0; i < n; ++i) {
    const double v = flat(i);
    if (!std::isfinite(v))
      throw LoadError(file, field,
                      "element " + std::to_string(i) + " is " + std::to_string(v) + " (not finite)");
  }
}

NpyArray parse_npy(const uint8_t* data, size_t size, const std::string& file, const std::string& field) {
  static const char kMagic[] = "\x93NUMPY";
  if (size < 10 || std::memcmp(data, kMagic, 6) != 0)
    throw LoadError(file, field, "not an .npy array (bad magic string)");
  const uint8_t major = data[6], minor = data[7];
  if (major < 1 || major > 3 || minor != 0)
    throw LoadError(file, field,
                    "unsupported .npy format version " + std::to_string(major) + "." + std::to_string(minor));
  size_t header_len = 0, header_start = 0;
  if (major == 1) {
    header_len = size_t(data[8]) | size_t(data[9]) << 8;
    header_start = 10;
  } else {
    if (size < 12) throw LoadError(file, field, "truncated .npy header");
    header_len = size_t(data[8]) | size_t(data[9]) << 8 | size_t(data[10]) << 16 | size_t(data[11]) << 24;
    header_start = 12;
  }
  if (header_start + header_len > size) throw LoadError(file, field, "truncated .npy header");
  std::string header(reinterpret_cast<const char*>(data + header_start), header_len);
  if (header.empty() || header.back() != '\n')
    throw LoadError(file, field, "malformed .npy header (no terminating newline)");

  HeaderParser parser(header.substr(0, header.size() - 1), file, field);
  std::optional<std::string> descr;
  std::optional<bool> fortran;
  std::optional<std::vector<size_t>> shape;
  for (auto& entry : parser.parse_dict()) {
    // Named references, not a structured binding: lambdas cannot capture bindings before C++20
    // (clang, which builds the fuzzers, rejects it).
    const auto& key = entry.first;
    auto& value = entry.second;
    using V = HeaderParser::Value;
    auto wrong = [&](const char* what) {
      return LoadError(file, field, "header key '" + key + "' must be " + what);
    };
    if (key == "descr") {
      if (descr || value.type != V::Str) throw wrong("given once, as a dtype string");
      descr = value.str;
    } else if (key == "fortran_order") {
      if (fortran || value.type != V::Bool) throw wrong("given once, as True or False");
      fortran = value.boolean;
    } else if (key == "shape") {
      if (shape || value.type != V::Tuple) throw wrong("given once, as a tuple of integers");
      shape = value.tuple;
    } else {
      throw LoadError(file, field, "unexpected .npy header key '" + key + "'");
    }
  }
  if (!descr) throw LoadError(file, field, "the .npy header has no 'descr'");
  if (!fortran) throw LoadError(file, field, "the .npy header has no 'fortran_order'");
  if (!shape) throw LoadError(file, field, "the .npy header has no 'shape'");

  const Dtype dt = parse_descr(*descr, file, field);
  NpyArray a;
  a.file = file;
  a.field = field;
  a.descr = *descr;
  a.kind = dt.kind;
  a.item_size = dt.size;
  a.shape = *shape;
  a.fortran_order = *fortran;
  if (a.is_object()) return a;  // pickled payload: kept as a placeholder, never unpickled

  const size_t payload = size - header_start - header_len;
  // Element count and byte size, refusing shapes whose product overflows (a corrupt header must
  // not wrap around to a small number).
  size_t need = a.item_size;
  for (size_t extent : a.shape) {
    if (extent != 0 && need > std::numeric_limits<size_t>::max() / extent)
      throw LoadError(file, field, "shape " + a.shape_string() + " is too large");
    need *= extent;
  }
  if (payload < need)
    throw LoadError(file, field,
                    "truncated data: shape " + a.shape_string() + " of " + a.descr + " needs " +
                        std::to_string(need) + " bytes, found " + std::to_string(payload));
  if (payload > need)
    throw LoadError(
        file, field,
        std::to_string(payload - need) + " unexpected bytes after the data of shape " + a.shape_string());
  const uint8_t* src = data + header_start + header_len;
  a.bytes.assign(src, src + need);
  if (dt.swap)
    for (size_t i = 0; i < need; i += a.item_size)
      std::reverse(a.bytes.begin() + long(i), a.bytes.begin() + long(i + a.item_size));
  return a;
}

NpyArray read_npy(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LoadError(path.string(), "", "cannot open file");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse_npy(bytes.data(), bytes.size(), path.string(), path.filename().string());
}

}  // namespace ctrlavatar::geometry
