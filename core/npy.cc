#include "core/npy.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>

#include "core/error.h"
#include "core/file.h"

namespace sinew {

const char* ToString(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32: return "<f4";
    case NpyDtype::kFloat64: return "<f8";
    case NpyDtype::kInt32: return "<i4";
    case NpyDtype::kUInt8: return "|u1";
  }
  return "?";
}

size_t DtypeSize(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32: return 4;
    case NpyDtype::kFloat64: return 8;
    case NpyDtype::kInt32: return 4;
    case NpyDtype::kUInt8: return 1;
  }
  return 0;
}

int64_t NpyArray::size() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

double NpyArray::At(int64_t i) const {
  const uint8_t* p = bytes.data() + i * DtypeSize(dtype);
  switch (dtype) {
    case NpyDtype::kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
    case NpyDtype::kFloat64: { double v; std::memcpy(&v, p, 8); return v; }
    case NpyDtype::kInt32: { int32_t v; std::memcpy(&v, p, 4); return v; }
    case NpyDtype::kUInt8: return *p;
  }
  return 0;
}

namespace {

// Calls f with the array's elements as a typed pointer (float, double, int32_t or uint8_t). The
// bytes are copied into an aligned buffer of that type first when they are not aligned for it.
template <typename F>
void VisitNpyData(const NpyArray& a, F&& f) {
  auto visit = [&](auto tag) {
    using T = decltype(tag);
    if (reinterpret_cast<uintptr_t>(a.bytes.data()) % alignof(T) == 0) {
      f(reinterpret_cast<const T*>(a.bytes.data()));
    } else {
      std::vector<T> copy(size_t(a.size()));
      if (!copy.empty()) std::memcpy(copy.data(), a.bytes.data(), copy.size() * sizeof(T));
      f(static_cast<const T*>(copy.data()));
    }
  };
  switch (a.dtype) {
    case NpyDtype::kFloat32: return visit(float());
    case NpyDtype::kFloat64: return visit(double());
    case NpyDtype::kInt32: return visit(int32_t());
    case NpyDtype::kUInt8: return visit(uint8_t());
  }
}

}  // namespace

std::string NpyArray::ShapeString() const {
  std::ostringstream ss;
  ss << "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    ss << (i ? ", " : "") << shape[i];
  }
  if (shape.size() == 1) ss << ",";
  ss << ")";
  return ss.str();
}

namespace {

// Finds the value text after 'key': in the header dict.
std::string HeaderValue(const std::string& header, const std::string& key,
                        const std::string& name) {
  const std::string quoted1 = "'" + key + "'", quoted2 = "\"" + key + "\"";
  size_t pos = header.find(quoted1);
  if (pos == std::string::npos) pos = header.find(quoted2);
  if (pos == std::string::npos) {
    SINEW_THROW_INPUT() << name << ": NPY header has no '" << key << "' field";
  }
  pos = header.find(':', pos);
  if (pos == std::string::npos) SINEW_THROW_INPUT() << name << ": malformed NPY header";
  ++pos;
  while (pos < header.size() && header[pos] == ' ') ++pos;
  size_t end = pos;
  if (pos < header.size() && header[pos] == '(') {
    end = header.find(')', pos);
    if (end == std::string::npos) SINEW_THROW_INPUT() << name << ": malformed NPY shape";
    return header.substr(pos, end - pos + 1);
  }
  while (end < header.size() && header[end] != ',' && header[end] != '}') ++end;
  std::string v = header.substr(pos, end - pos);
  while (!v.empty() && v.back() == ' ') v.pop_back();
  return v;
}

// Magic, version and header of `contents` (the file's first bytes at least up to the end of the
// header): dtype and shape into *a (no bytes), the data offset and byte count.
void ParseNpyHeader(const std::string& contents, const std::string& name, NpyArray* out, size_t* data_offset,
                    size_t* data_bytes) {
  static const char kMagic[] = "\x93NUMPY";
  if (contents.size() < 10 || std::memcmp(contents.data(), kMagic, 6) != 0) {
    SINEW_THROW_INPUT() << name << ": not an NPY file (bad magic)";
  }
  const int major = static_cast<uint8_t>(contents[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<uint8_t>(contents[8]) | (static_cast<uint8_t>(contents[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (contents.size() < 12) SINEW_THROW_INPUT() << name << ": truncated NPY header";
    header_len = 0;
    for (int i = 0; i < 4; ++i) header_len |= size_t(static_cast<uint8_t>(contents[8 + i])) << (8 * i);
    offset = 12;
  } else {
    SINEW_THROW_INPUT() << name << ": unsupported NPY version " << major << " (expected 1, 2 or 3)";
  }
  if (header_len > contents.size() - offset) {
    SINEW_THROW_INPUT() << name << ": truncated NPY header";
  }
  const std::string header = contents.substr(offset, header_len);
  offset += header_len;

  NpyArray& a = *out;
  a.shape.clear();
  a.bytes.clear();
  std::string descr = HeaderValue(header, "descr", name);
  if (descr.size() >= 2 && (descr.front() == '\'' || descr.front() == '"')) {
    descr = descr.substr(1, descr.size() - 2);
  }
  if (descr == "<f4") a.dtype = NpyDtype::kFloat32;
  else if (descr == "<f8") a.dtype = NpyDtype::kFloat64;
  else if (descr == "<i4") a.dtype = NpyDtype::kInt32;
  else if (descr == "|u1" || descr == "<u1") a.dtype = NpyDtype::kUInt8;
  else {
    SINEW_THROW_INPUT() << name << ": unsupported NPY dtype '" << descr
                        << "' (expected <f4, <f8, <i4 or |u1)";
  }
  const std::string fortran = HeaderValue(header, "fortran_order", name);
  if (fortran != "False") {
    SINEW_THROW_INPUT() << name << ": Fortran-order NPY arrays are not supported (expected C order)";
  }
  std::string shape = HeaderValue(header, "shape", name);
  if (shape.size() < 2 || shape.front() != '(' || shape.back() != ')') {
    SINEW_THROW_INPUT() << name << ": malformed NPY shape '" << shape << "'";
  }
  shape = shape.substr(1, shape.size() - 2);
  std::stringstream ss(shape);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t b = item.find_first_not_of(" L");
    if (b == std::string::npos) continue;
    item = item.substr(b);
    while (!item.empty() && (item.back() == ' ' || item.back() == 'L')) item.pop_back();
    char* end = nullptr;
    const long long d = std::strtoll(item.c_str(), &end, 10);
    if (end == item.c_str() || *end != '\0' || d < 0 || d > (1LL << 40)) {
      SINEW_THROW_INPUT() << name << ": bad NPY dimension '" << item << "'";
    }
    a.shape.push_back(d);
  }
  // Overflow-safe size check.
  const size_t elem = DtypeSize(a.dtype);
  unsigned __int128 total = elem;
  for (int64_t d : a.shape) {
    total *= static_cast<unsigned __int128>(d);
    if (total > (unsigned __int128)(1ULL << 46)) {
      SINEW_THROW_INPUT() << name << ": NPY array too large " << a.ShapeString();
    }
  }
  *data_offset = offset;
  *data_bytes = static_cast<size_t>(total);
}

}  // namespace

NpyArray ParseNpy(const std::string& contents, const std::string& name) {
  NpyArray a;
  size_t offset = 0, nbytes = 0;
  ParseNpyHeader(contents, name, &a, &offset, &nbytes);
  if (contents.size() - offset < nbytes) {
    SINEW_THROW_INPUT() << name << ": truncated NPY data (shape " << a.ShapeString() << " needs "
                        << nbytes << " bytes, file has " << contents.size() - offset << ")";
  }
  a.bytes.assign(contents.begin() + offset, contents.begin() + offset + nbytes);
  return a;
}

NpyArray ReadNpy(const std::string& path) { return ParseNpy(ReadFileToString(path), path); }

NpyFileHeader ReadNpyHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) SINEW_THROW_INPUT() << path << ": cannot open NPY file";
  in.seekg(0, std::ios::end);
  const int64_t file_size = int64_t(in.tellg());
  in.seekg(0);
  // The header (at most 12 + 2^32 bytes by the format, in practice a few hundred) is read first.
  std::string prefix(size_t(std::min<int64_t>(file_size, 12)), '\0');
  in.read(&prefix[0], std::streamsize(prefix.size()));
  size_t header_len = 0;
  if (prefix.size() >= 10) {
    header_len = prefix[6] == 1 ? (uint8_t(prefix[8]) | (size_t(uint8_t(prefix[9])) << 8))
                                : prefix.size() >= 12 ? (uint8_t(prefix[8]) | (size_t(uint8_t(prefix[9])) << 8) |
                                                         (size_t(uint8_t(prefix[10])) << 16) |
                                                         (size_t(uint8_t(prefix[11])) << 24))
                                                      : 0;
  }
  const size_t want = size_t(std::min<int64_t>(file_size, int64_t(12 + std::min<size_t>(header_len, 1 << 24))));
  if (want > prefix.size()) {
    const size_t have = prefix.size();
    prefix.resize(want);
    in.read(&prefix[have], std::streamsize(want - have));
  }
  NpyFileHeader h;
  NpyArray a;
  ParseNpyHeader(prefix, path, &a, &h.data_offset, &h.data_bytes);
  h.dtype = a.dtype;
  h.shape = a.shape;
  if (file_size - int64_t(h.data_offset) < int64_t(h.data_bytes)) {
    SINEW_THROW_INPUT() << path << ": truncated NPY data (shape " << a.ShapeString() << " needs " << h.data_bytes
                        << " bytes, file has " << file_size - int64_t(h.data_offset) << ")";
  }
  return h;
}

std::string SerializeNpy(const NpyArray& a) {
  SINEW_CHECK_EQ(static_cast<size_t>(a.size()) * DtypeSize(a.dtype), a.bytes.size());
  std::string header = std::string("{'descr': '") + ToString(a.dtype) +
                       "', 'fortran_order': False, 'shape': " + a.ShapeString() + ", }";
  // Pad so that data starts on a multiple of 64 bytes; header ends with '\n'.
  const size_t prefix = 10;
  size_t total = prefix + header.size() + 1;
  const size_t padded = (total + 63) / 64 * 64;
  header.append(padded - total, ' ');
  header.push_back('\n');
  std::string out;
  const bool v2 = header.size() > 65535;
  out.append("\x93NUMPY", 6);
  out.push_back(v2 ? 2 : 1);
  out.push_back(0);
  if (v2) {
    const uint32_t n = header.size();
    for (int i = 0; i < 4; ++i) out.push_back(char((n >> (8 * i)) & 0xff));
  } else {
    out.push_back(char(header.size() & 0xff));
    out.push_back(char((header.size() >> 8) & 0xff));
  }
  out += header;
  out.append(reinterpret_cast<const char*>(a.bytes.data()), a.bytes.size());
  return out;
}

void WriteNpy(const std::string& path, const NpyArray& array) {
  WriteFileAtomic(path, SerializeNpy(array));
}

NpyArray MakeNpy(NpyDtype dtype, std::vector<int64_t> shape, const double* values) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  const int64_t n = a.size();
  a.bytes.resize(n * DtypeSize(dtype));
  uint8_t* p = a.bytes.data();
  for (int64_t i = 0; i < n; ++i) {
    switch (dtype) {
      case NpyDtype::kFloat32: { const float v = float(values[i]); std::memcpy(p + 4 * i, &v, 4); break; }
      case NpyDtype::kFloat64: std::memcpy(p + 8 * i, &values[i], 8); break;
      case NpyDtype::kInt32: { const int32_t v = int32_t(std::lround(values[i])); std::memcpy(p + 4 * i, &v, 4); break; }
      case NpyDtype::kUInt8: p[i] = uint8_t(std::lround(std::min(255.0, std::max(0.0, values[i])))); break;
    }
  }
  return a;
}

template <typename T>
static NpyArray MakeTyped(NpyDtype dtype, std::vector<int64_t> shape, const std::vector<T>& v) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  SINEW_CHECK_EQ(static_cast<size_t>(a.size()), v.size());
  a.bytes.resize(v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(a.bytes.data(), v.data(), a.bytes.size());
  return a;
}

NpyArray MakeNpy(std::vector<int64_t> shape, const std::vector<float>& v) {
  return MakeTyped(NpyDtype::kFloat32, std::move(shape), v);
}
NpyArray MakeNpy(std::vector<int64_t> shape, const std::vector<int32_t>& v) {
  return MakeTyped(NpyDtype::kInt32, std::move(shape), v);
}
NpyArray MakeNpy(std::vector<int64_t> shape, const std::vector<uint8_t>& v) {
  return MakeTyped(NpyDtype::kUInt8, std::move(shape), v);
}

NpyArray MatrixToNpy(const Eigen::MatrixXd& m, NpyDtype dtype) {
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> r = m;
  return MakeNpy(dtype, {int64_t(m.rows()), int64_t(m.cols())}, r.data());
}

Eigen::MatrixXd NpyToMatrix(const NpyArray& a, const std::string& name, int64_t expected_cols) {
  if (a.shape.size() != 2 && a.shape.size() != 1) {
    SINEW_THROW_INPUT() << name << ": expected a 2-D array, got shape " << a.ShapeString();
  }
  const int64_t rows = a.shape[0];
  const int64_t cols = a.shape.size() == 2 ? a.shape[1] : 1;
  if (expected_cols >= 0 && cols != expected_cols) {
    SINEW_THROW_INPUT() << name << ": expected " << expected_cols << " columns, got shape "
                        << a.ShapeString();
  }
  Eigen::MatrixXd m(rows, cols);
  VisitNpyData(a, [&](const auto* data) {
    using T = std::remove_const_t<std::remove_pointer_t<decltype(data)>>;
    using RowMajor = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    m = Eigen::Map<const RowMajor>(data, rows, cols).template cast<double>();
  });
  return m;
}

std::vector<double> NpyToVector(const NpyArray& a) {
  std::vector<double> v(a.size());
  VisitNpyData(a, [&](const auto* data) { std::copy(data, data + a.size(), v.begin()); });
  return v;
}

void CheckFinite(const NpyArray& a, const std::string& name) {
  if (a.dtype != NpyDtype::kFloat32 && a.dtype != NpyDtype::kFloat64) return;
  int64_t bad = -1;
  VisitNpyData(a, [&](const auto* data) {
    for (int64_t i = 0; i < a.size() && bad < 0; ++i)
      if (!std::isfinite(double(data[i]))) bad = i;
  });
  if (bad < 0) return;
  std::ostringstream idx;
  int64_t rem = bad;
  std::vector<int64_t> index(a.shape.size());
  for (int d = int(a.shape.size()) - 1; d >= 0; --d) {
    index[d] = a.shape[d] ? rem % a.shape[d] : 0;
    rem = a.shape[d] ? rem / a.shape[d] : 0;
  }
  for (size_t d = 0; d < index.size(); ++d) idx << (d ? "," : "") << index[d];
  SINEW_THROW_INPUT() << name << ": non-finite value (NaN or Inf) at index [" << idx.str() << "]";
}

void CheckShape(const NpyArray& a, const std::vector<int64_t>& expected, const std::string& name) {
  bool ok = a.shape.size() == expected.size();
  for (size_t i = 0; ok && i < expected.size(); ++i) {
    ok = expected[i] < 0 || expected[i] == a.shape[i];
  }
  if (!ok) {
    std::ostringstream e;
    e << "(";
    for (size_t i = 0; i < expected.size(); ++i) {
      e << (i ? ", " : "") << (expected[i] < 0 ? std::string("*") : std::to_string(expected[i]));
    }
    e << ")";
    SINEW_THROW_INPUT() << name << ": expected shape " << e.str() << ", got " << a.ShapeString();
  }
}

}  // namespace sinew
