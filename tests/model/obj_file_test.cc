// ReadObjFile (model/head_delivery.h): sinew's own OBJ reader for a studio's heads and scans.
#include <gtest/gtest.h>

#include "core/file.h"
#include "model/head_delivery.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

TEST(ObjFile, Nominal) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("a.obj"),
                  "o head\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng skin\nf 1/1/1 2/1/1 3/1/1 4/1/1\n"
                  "g eye_left\nv 0 0 1\nv 1 0 1\nv 0.5 1 1\nf -3 -2 -1\n");
  const ObjFile obj = ReadObjFile(tmp.File("a.obj"), 10.0);
  ASSERT_EQ(obj.mesh.vertices.rows(), 7);
  ASSERT_EQ(obj.mesh.faces.rows(), 3);  // the quad as two triangles, then the triangle
  EXPECT_EQ(obj.mesh.vertices.row(2), Eigen::RowVector3d(10, 10, 0));
  EXPECT_EQ(obj.mesh.faces.row(2), Eigen::RowVector3i(4, 5, 6));
  EXPECT_EQ(obj.labels, (std::vector<std::string>{"head", "skin", "eye_left"}));
  EXPECT_EQ(obj.face_lines, (std::vector<int>{7, 7, 12}));
}

// Finiteness used to be checked before the unit scale (the OBJ fuzz target checks it after), so
// 1e308 cm became an infinite vertex in mm.
TEST(ObjFile, VertexOverflowingTheUnitScaleIsAnError) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("big.obj"), "v 0 0 0\nv 1e308 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_EQ(ReadObjFile(tmp.File("big.obj")).mesh.vertices(1, 0), 1e308);
  EXPECT_INPUT_ERROR(ReadObjFile(tmp.File("big.obj"), 10.0),
                     "big.obj:2: vertex 1 is not finite (NaN or Inf once in mm): 'v 1e308 0 0'");
}

}  // namespace
}  // namespace sinew
