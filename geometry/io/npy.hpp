#pragma once
// NumPy .npy arrays, read strictly: the magic string, format version 1.0/2.0/3.0, a header dict with
// exactly the keys 'descr', 'fortran_order' and 'shape', a numeric or boolean dtype in either byte
// order, and exactly as many data bytes as the shape needs. Arrays of pickled Python objects
// (dtype '|O') are recognised and kept as an empty placeholder: callers skip them unless they need
// the key, and then get_numeric() says why it cannot be read.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace ctrlavatar::geometry {

enum class NpyKind { Float, SignedInt, UnsignedInt, Bool, Object };

struct NpyArray {
  std::string file;   // where it came from, for error messages
  std::string field;  // the key in an .npz, or the file name of an .npy
  std::string descr;  // the dtype as written, e.g. "<f4"
  NpyKind kind = NpyKind::Float;
  size_t item_size = 0;
  std::vector<size_t> shape;
  bool fortran_order = false;
  std::vector<uint8_t> bytes;  // element data converted to host byte order, still in file order

  size_t size() const;  // element count (1 for a 0-d array)
  size_t ndim() const { return shape.size(); }
  bool is_object() const { return kind == NpyKind::Object; }
  // Element i of the array in C (row-major) order, whatever the storage order.
  double flat(size_t i) const;
  // All elements in C order as doubles (integers up to 2^53 are exact).
  std::vector<double> to_doubles() const;
  // Throws LoadError naming file and field unless shape matches; -1 in `expected` matches any extent.
  void require_shape(const std::vector<long>& expected) const;
  // Throws unless the dtype is a number (not an object array).
  void require_numeric() const;
  // Throws unless every element is finite.
  void require_finite() const;
  std::string shape_string() const;  // "(10475, 3, 400)"
};

// Parses an .npy image held in memory; `file` and `field` only label errors.
NpyArray parse_npy(const uint8_t* data, size_t size, const std::string& file, const std::string& field);
NpyArray read_npy(const std::filesystem::path& path);

}  // namespace ctrlavatar::geometry
