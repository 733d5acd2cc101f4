#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.h"
#include "core/file.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "core/random.h"
#include "core/rigid.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

TEST(Rigid, AxisAngleRoundTrip) {
  Random rng(3);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d aa(rng.Normal(), rng.Normal(), rng.Normal());
    Eigen::Vector3d aa_small = aa * (i < 50 ? 1.0 : 1e-9);
    if (aa_small.norm() > 3.1) aa_small *= 3.0 / aa_small.norm();
    const Eigen::Matrix3d R = AxisAngleToRotation<double>(aa_small);
    EXPECT_NEAR((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
    EXPECT_NEAR(R.determinant(), 1, 1e-12);
    EXPECT_NEAR((RotationToAxisAngle(R) - aa_small).norm(), 0, 1e-9);
    const Eigen::Matrix3d ref = Eigen::AngleAxisd(aa_small.norm(), aa_small.normalized()).toRotationMatrix();
    if (aa_small.norm() > 1e-6) {
      EXPECT_NEAR((R - ref).norm(), 0, 1e-12);
    }
  }
}

TEST(Rigid, ComposeAndInverse) {
  const Rigid3d a = Rigid3d::FromAxisAngle({0.1, -0.2, 0.3}, {1, 2, 3});
  const Rigid3d b = Rigid3d::FromAxisAngle({-0.3, 0.2, 0.1}, {-4, 5, 0.5});
  const Eigen::Vector3d x(0.3, -7, 2);
  EXPECT_NEAR(((a * b) * x - a * (b * x)).norm(), 0, 1e-12);
  EXPECT_NEAR((a.Inverse() * (a * x) - x).norm(), 0, 1e-12);
  double v[6];
  a.ToVector6(v);
  const Rigid3d c = Rigid3d::FromVector6(v);
  EXPECT_NEAR((c.rotation - a.rotation).norm(), 0, 1e-12);
  EXPECT_NEAR((c.translation - a.translation).norm(), 0, 1e-12);
}

TEST(Rigid, YawPitchConvention) {
  const Eigen::Vector3d forward(0, 0, 1);
  EXPECT_GT((YawPitchToRotation(0.3, 0.0) * forward).x(), 0.2);  // yaw > 0 looks to +X
  EXPECT_GT((YawPitchToRotation(0.0, 0.3) * forward).y(), 0.2);  // pitch > 0 looks up
}

TriMesh Tetra() {
  TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return m;
}

TEST(Mesh, ObjAndPlyRoundTrip) {
  testing::TempDir tmp;
  TriMesh m = Tetra();
  m.vertices *= 12.345678901;
  for (const char* ext : {"obj", "ply"}) {
    const std::string path = tmp.File(std::string("t.") + ext);
    WriteMesh(path, m);
    const TriMesh r = ReadMesh(path);
    ASSERT_EQ(r.vertices.rows(), 4);
    ASSERT_EQ(r.faces.rows(), 4);
    EXPECT_NEAR((r.vertices - m.vertices).cwiseAbs().maxCoeff(), 0, 1e-6) << ext;
    EXPECT_EQ(r.faces, m.faces) << ext;
  }
}

TEST(Mesh, QuadsAreTriangulated) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("q.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  const TriMesh r = ReadMesh(tmp.File("q.obj"));
  EXPECT_EQ(r.faces.rows(), 2);
  const Eigen::MatrixX3d n = VertexNormals(r.vertices, r.faces);
  for (int v = 0; v < 4; ++v) EXPECT_NEAR(n(v, 2), 1.0, 1e-12);
  EXPECT_NEAR(VertexAreas(r.vertices, r.faces).sum(), 1.0, 1e-12);
}

TEST(Mesh, BadFiles) {
  testing::TempDir tmp;
  EXPECT_THROW(ReadMesh(tmp.File("missing.obj")), InputError);
  EXPECT_THROW(ReadMesh(tmp.File("x.stl")), InputError);
  WriteFileAtomic(tmp.File("empty.obj"), "# nothing\n");
  EXPECT_THROW(ReadMesh(tmp.File("empty.obj")), InputError);
  TriMesh m = Tetra();
  m.vertices(2, 1) = std::nan("");
  try {
    ValidateMesh(m, "n.obj");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "n.obj: vertex 2 is not finite (NaN or Inf)");
  }
}

// OpenMesh's OBJ reader aborted the process on an assertion for a face corner without a vertex
// index (found by tests/fuzz/obj_fuzz.cc), and read a face naming a missing vertex or a NaN
// vertex as "no faces". sinew checks the records first and names the line.
TEST(Mesh, MalformedObjRecordsNameTheLine) {
  testing::TempDir tmp;
  const std::string head = "# a triangle\nv 0 0 0\nv 1 0 0\nv 0 1 0\n";
  WriteFileAtomic(tmp.File("corner.obj"), head + "f /1/1 2//1 3//1\n");
  EXPECT_INPUT_ERROR(ReadMesh(tmp.File("corner.obj")),
                     "corner.obj:5: face corner 1 needs a vertex index 1..3 (or -1..-3), got 'f /1/1 2//1 3//1'");
  WriteFileAtomic(tmp.File("missing.obj"), head + "f 1 2 4\n");
  EXPECT_INPUT_ERROR(ReadMesh(tmp.File("missing.obj")), "missing.obj:5: face corner 3 needs a vertex index 1..3");
  WriteFileAtomic(tmp.File("nan.obj"), head + "v nan 0 0\nf 1 2 3\n");
  EXPECT_INPUT_ERROR(ReadMesh(tmp.File("nan.obj")), "nan.obj:5: expected 'v x y z' with finite numbers");
  WriteFileAtomic(tmp.File("two.obj"), head + "f 1 2\n");
  EXPECT_INPUT_ERROR(ReadMesh(tmp.File("two.obj")), "two.obj:5: a face needs at least 3 vertices");
  // Relative indices, texture and normal indices and CRLF line ends still read.
  WriteFileAtomic(tmp.File("ok.obj"), "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nvt 0 0\r\nvn 0 0 1\r\nf -3/1/1 -2/1/1 -1/1/1\r\n");
  EXPECT_EQ(ReadMesh(tmp.File("ok.obj")).faces.rows(), 1);
}

TEST(Mesh, SurfacePointFollowsNormal) {
  const TriMesh m = Tetra();
  const Eigen::MatrixX3d n = VertexNormals(m.vertices, m.faces);
  SurfacePoint p;
  p.triangle = 3;
  p.barycentric = Eigen::Vector3d(1, 1, 1) / 3;
  p.depth_mm = 0.0;
  const Eigen::Vector3d on = EvaluateSurfacePoint(p, m.vertices, m.faces, n);
  EXPECT_NEAR((on - Eigen::Vector3d(1, 1, 1) / 3).norm(), 0, 1e-12);
  p.depth_mm = -0.5;
  const Eigen::Vector3d below = EvaluateSurfacePoint(p, m.vertices, m.faces, n);
  EXPECT_NEAR((below - on).norm(), 0.5, 1e-12);
  EXPECT_LT((below - on).dot(Eigen::Vector3d(1, 1, 1)), 0);  // beneath the outward face
}

TEST(File, StagedDirectoryLeavesNothingOnFailure) {
  testing::TempDir tmp;
  const std::string out = tmp.File("out");
  {
    StagedDirectory staged(out);
    WriteFileAtomic(JoinPath(staged.path(), "a.txt"), "x");
    // destroyed without Commit()
  }
  EXPECT_FALSE(FileExists(out));
  EXPECT_TRUE(std::filesystem::is_empty(tmp.path()));
  {
    StagedDirectory staged(out);
    WriteFileAtomic(JoinPath(staged.path(), "a.txt"), "y");
    staged.Commit();
  }
  EXPECT_EQ(ReadFileToString(JoinPath(out, "a.txt")), "y");
  EXPECT_THROW(StagedDirectory(out, /*replace=*/false), InputError);
}

TEST(File, ReadingADirectoryIsAnInputError) {
  testing::TempDir tmp;
  EXPECT_INPUT_ERROR(ReadFileToString(tmp.path()), "is a directory, expected a file");
  EXPECT_INPUT_ERROR(ReadFileToString(tmp.File("missing")), "cannot open file for reading");
}

TEST(Parallel, IndependentOfThreadCount) {
  std::vector<double> a(1000), b(1000);
  ParallelFor(0, 1000, 1, [&](int i) { a[i] = std::sin(i); });
  ParallelFor(0, 1000, 4, [&](int i) { b[i] = std::sin(i); });
  EXPECT_EQ(a, b);
  EXPECT_THROW(ParallelFor(0, 10, 2, [](int i) { if (i == 5) throw InputError("x"); }), InputError);
}

TEST(Random, DeterministicAndRoughlyNormal) {
  Random a(42), b(42);
  double sum = 0, sum2 = 0;
  for (int i = 0; i < 20000; ++i) {
    const double x = a.Normal();
    EXPECT_EQ(x, b.Normal());
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / 20000, 0, 0.03);
  EXPECT_NEAR(sum2 / 20000, 1, 0.04);
  EXPECT_NE(Random(1).Fork(1).Next(), Random(1).Fork(2).Next());
}

}  // namespace
}  // namespace sinew
