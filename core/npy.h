#pragma once
// NPY (NumPy format 1.0/2.0/3.0) arrays: float32, float64, int32, uint8; little-endian, C order.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace sinew {

enum class NpyDtype { kFloat32, kFloat64, kInt32, kUInt8 };
const char* ToString(NpyDtype dtype);  // "<f4", "<f8", "<i4", "|u1"
size_t DtypeSize(NpyDtype dtype);

// An n-dimensional array as raw little-endian bytes.
struct NpyArray {
  NpyDtype dtype = NpyDtype::kFloat32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;

  int64_t size() const;  // number of elements
  // Element i converted to double (any dtype).
  double At(int64_t i) const;
  std::string ShapeString() const;  // "(7000, 3000, 3)"
};

// Parses NPY bytes; `name` (usually the path) appears in error messages.
// Throws InputError on a bad magic, header, dtype, Fortran order or truncated data.
NpyArray ParseNpy(const std::string& contents, const std::string& name);
NpyArray ReadNpy(const std::string& path);

// An NPY file's header without its data: for streaming large arrays into buffers of one's own.
struct NpyFileHeader {
  NpyDtype dtype = NpyDtype::kFloat32;
  std::vector<int64_t> shape;
  size_t data_offset = 0;  // bytes from the start of the file
  size_t data_bytes = 0;
};
// Checks what ParseNpy checks, and that the file holds all the data the shape needs.
NpyFileHeader ReadNpyHeader(const std::string& path);
std::string SerializeNpy(const NpyArray& array);
// Writes atomically.
void WriteNpy(const std::string& path, const NpyArray& array);

// Builds arrays from typed data.
NpyArray MakeNpy(NpyDtype dtype, std::vector<int64_t> shape, const double* values);
NpyArray MakeNpy(std::vector<int64_t> shape, const std::vector<float>& values);
NpyArray MakeNpy(std::vector<int64_t> shape, const std::vector<int32_t>& values);
NpyArray MakeNpy(std::vector<int64_t> shape, const std::vector<uint8_t>& values);

// Row-major matrix helpers. A 2-D array (rows, cols) <-> Eigen matrix of doubles.
// `expected_cols` < 0 accepts any; otherwise a mismatch throws InputError naming `name`.
NpyArray MatrixToNpy(const Eigen::MatrixXd& m, NpyDtype dtype = NpyDtype::kFloat32);
Eigen::MatrixXd NpyToMatrix(const NpyArray& a, const std::string& name, int64_t expected_cols = -1);
std::vector<double> NpyToVector(const NpyArray& a);
// Throws InputError unless every element is finite.
void CheckFinite(const NpyArray& a, const std::string& name);
// Throws InputError unless the shape matches; -1 in `expected` is a wildcard.
void CheckShape(const NpyArray& a, const std::vector<int64_t>& expected, const std::string& name);

}  // namespace sinew
