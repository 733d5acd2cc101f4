#include "core/npy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/error.h"
#include "core/file.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::ErrorOf;

TEST(Npy, Nominal) {
  testing::TempDir tmp;
  for (NpyDtype dtype : {NpyDtype::kFloat32, NpyDtype::kFloat64, NpyDtype::kInt32, NpyDtype::kUInt8}) {
    std::vector<double> values;
    for (int i = 0; i < 24; ++i) values.push_back(i * 3 % 17);
    const NpyArray a = MakeNpy(dtype, {2, 3, 4}, values.data());
    const std::string path = tmp.File(std::string("a") + std::to_string(int(dtype)) + ".npy");
    WriteNpy(path, a);
    const NpyArray b = ReadNpy(path);
    EXPECT_EQ(b.dtype, dtype);
    EXPECT_EQ(b.shape, a.shape);
    EXPECT_EQ(b.bytes, a.bytes);
    for (int i = 0; i < 24; ++i) EXPECT_EQ(b.At(i), values[i]);
  }
}

TEST(Npy, HeaderIsAlignedAndNumpyCompatible) {
  const NpyArray a = MakeNpy({3}, std::vector<float>{1, 2, 3});
  const std::string s = SerializeNpy(a);
  EXPECT_EQ(s.substr(0, 6), "\x93NUMPY");
  EXPECT_EQ((s.size() - 12) % 64, 0u);  // 10-byte prefix + header padded to 64, then 12 data bytes
  EXPECT_NE(s.find("'shape': (3,)"), std::string::npos);
  EXPECT_EQ(s[s.size() - 12 - 1], '\n');
}

TEST(Npy, EmptyAndScalarShapes) {
  const NpyArray e = MakeNpy({0, 3}, std::vector<float>{});
  const NpyArray r = ParseNpy(SerializeNpy(e), "e");
  EXPECT_EQ(r.shape, (std::vector<int64_t>{0, 3}));
  EXPECT_EQ(r.size(), 0);
}

TEST(Npy, MatrixRoundTrip) {
  Eigen::MatrixXd m(3, 2);
  m << 1, 2, 3, 4, 5, 6;
  const NpyArray a = MatrixToNpy(m, NpyDtype::kFloat64);
  EXPECT_EQ(a.At(1), 2.0);  // C order
  EXPECT_EQ(NpyToMatrix(a, "m"), m);
  EXPECT_THROW(NpyToMatrix(a, "m", 3), InputError);
}

TEST(Npy, RejectsBadFiles) {
  const NpyArray a = MakeNpy({4, 3}, std::vector<float>(12, 1.0f));
  const std::string good = SerializeNpy(a);
  // Truncated data.
  try {
    ParseNpy(good.substr(0, good.size() - 5), "x.npy");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("x.npy: truncated NPY data"), std::string::npos) << e.what();
  }
  // Bad magic.
  std::string bad = good;
  bad[1] = 'X';
  EXPECT_THROW(ParseNpy(bad, "x"), InputError);
  // Truncated header.
  EXPECT_THROW(ParseNpy(good.substr(0, 30), "x"), InputError);
  // Unsupported dtype.
  std::string i8 = good;
  i8.replace(i8.find("<f4"), 3, "<i8");
  try {
    ParseNpy(i8, "y.npy");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("unsupported NPY dtype '<i8'"), std::string::npos);
  }
  // Fortran order.
  std::string f = good;
  f.replace(f.find("False"), 5, "True ");
  EXPECT_THROW(ParseNpy(f, "x"), InputError);
  // Too small files.
  EXPECT_THROW(ParseNpy("", "x"), InputError);
  EXPECT_THROW(ReadNpy("/nonexistent/file.npy"), InputError);
}

TEST(Npy, HeaderWithoutData) {
  testing::TempDir tmp;
  const NpyArray a = MakeNpy({4, 3}, std::vector<float>(12, 1.0f));
  const std::string good = SerializeNpy(a);
  WriteFileAtomic(tmp.File("a.npy"), good);
  const NpyFileHeader h = ReadNpyHeader(tmp.File("a.npy"));
  EXPECT_EQ(h.dtype, NpyDtype::kFloat32);
  EXPECT_EQ(h.shape, (std::vector<int64_t>{4, 3}));
  EXPECT_EQ(h.data_bytes, 48u);
  EXPECT_EQ(h.data_offset + h.data_bytes, good.size());
  EXPECT_EQ(good.substr(h.data_offset), std::string(reinterpret_cast<const char*>(a.bytes.data()), a.bytes.size()));
  // The same checks as ParseNpy, and the data must be all there.
  WriteFileAtomic(tmp.File("cut.npy"), good.substr(0, good.size() - 1));
  EXPECT_NE(ErrorOf([&] { ReadNpyHeader(tmp.File("cut.npy")); }).find("cut.npy: truncated NPY data"), std::string::npos);
  WriteFileAtomic(tmp.File("head.npy"), good.substr(0, 20));
  EXPECT_NE(ErrorOf([&] { ReadNpyHeader(tmp.File("head.npy")); }).find("head.npy: truncated NPY header"), std::string::npos);
  WriteFileAtomic(tmp.File("empty.npy"), "");
  EXPECT_THROW(ReadNpyHeader(tmp.File("empty.npy")), InputError);
  EXPECT_THROW(ReadNpyHeader(tmp.File("absent.npy")), InputError);
}

TEST(Npy, CheckFiniteNamesIndex) {
  std::vector<float> v(6, 0.f);
  v[4] = std::nanf("");
  const NpyArray a = MakeNpy({2, 3}, v);
  try {
    CheckFinite(a, "m.npy");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.npy: non-finite value (NaN or Inf) at index [1,1]"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(CheckShape(a, {3, -1}, "m"), InputError);
  EXPECT_NO_THROW(CheckShape(a, {2, -1}, "m"));
}

}  // namespace
}  // namespace sinew
