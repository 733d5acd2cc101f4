// Actor package, dataset and muscle-file readers: round trips and bad inputs (issue 2).
#include <gtest/gtest.h>

#include <cmath>

#include "core/file.h"
#include "core/json.h"
#include "core/npy.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/muscles.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::ErrorOf;

// A tiny actor: a 4x4 vertex grid with two curves and three markers.
Actor TinyActor() {
  Actor a;
  a.name = "tiny";
  const int n = 4;
  a.neutral.vertices.resize(n * n, 3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) a.neutral.vertices.row(j * n + i) << i * 10.0, j * 10.0, 0.0;
  a.neutral.faces.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int v = j * n + i;
      a.neutral.faces.row(f++) << v, v + 1, v + n + 1;
      a.neutral.faces.row(f++) << v, v + n + 1, v + n;
    }
  for (int v = 0; v < n * n; ++v) a.face_mask.push_back(v);
  a.landmarks.assign(68, 5);
  a.joint_rest_positions[int(Joint::kJaw)] = Eigen::Vector3d(0, 5, -50);
  a.jaw_controls = {{"open", -0.1, 1.0}, {"lateral", -1, 1}, {"protrusion", -0.2, 1}};
  for (int c = 0; c < 2; ++c) {
    MuscleCurve m;
    m.name = c == 0 ? "a_L" : "a_R";
    m.mirror = c == 0 ? "a_R" : "a_L";
    m.side = c == 0 ? MuscleSide::kLeft : MuscleSide::kRight;
    m.region = MuscleRegion::kLower;
    for (int k = 0; k < 3; ++k) {
      SurfacePoint p;
      p.triangle = 2 * k + c;
      p.barycentric = Eigen::Vector3d(0.2, 0.3, 0.5);
      p.depth_mm = -2.0;
      m.points.push_back(p);
    }
    a.muscles.curves.push_back(m);
  }
  for (int k = 0; k < 3; ++k) {
    MarkerDefinition d;
    d.name = "m" + std::to_string(k);
    d.surface.triangle = k + 4;
    d.surface.barycentric = Eigen::Vector3d(1, 0, 0);
    d.surface.depth_mm = 0.5;
    d.stable = k == 0;
    a.markers.markers.push_back(d);
  }
  RigidPart eye;
  eye.name = "eye_left";
  eye.joint = Joint::kEyeLeft;
  eye.file = "parts/eye_left.obj";
  eye.is_eye = true;
  eye.mesh = a.neutral;
  a.parts.push_back(eye);
  return a;
}

TEST(Actor, Nominal) {
  testing::TempDir tmp;
  const Actor a = TinyActor();
  WriteActor(tmp.path(), a);
  const Actor b = ReadActor(tmp.path());
  EXPECT_EQ(b.neutral.faces, a.neutral.faces);
  EXPECT_NEAR((b.neutral.vertices - a.neutral.vertices).norm(), 0, 1e-9);
  EXPECT_EQ(b.muscles.size(), 2);
  EXPECT_EQ(b.muscles.curves[0].mirror, "a_R");
  EXPECT_EQ(b.markers.StableIndices(), std::vector<int>{0});
  ASSERT_EQ(b.parts.size(), 1u);
  EXPECT_TRUE(b.parts[0].is_eye);
  EXPECT_EQ(b.parts[0].eye.iris_radius_mm, a.parts[0].eye.iris_radius_mm);
  EXPECT_EQ(b.joint_rest_positions[int(Joint::kJaw)], a.joint_rest_positions[int(Joint::kJaw)]);
}

TEST(Actor, StrainsZeroAtNeutralAndSignOfStretch) {
  const Actor a = TinyActor();
  const Eigen::VectorXd rest = CurveLengths(a.muscles, a.neutral.vertices, a.neutral.faces);
  EXPECT_EQ(Strains(a.muscles, rest, a.neutral.vertices, a.neutral.faces).cwiseAbs().maxCoeff(), 0.0);
  Eigen::MatrixX3d stretched = a.neutral.vertices;
  stretched.col(0) *= 1.1;
  const Eigen::VectorXd g = Strains(a.muscles, rest, stretched, a.neutral.faces);
  EXPECT_GT(g.minCoeff(), 0.0);
  Eigen::MatrixX3d squashed = a.neutral.vertices;
  squashed.col(0) *= 0.9;
  EXPECT_LT(Strains(a.muscles, rest, squashed, a.neutral.faces).maxCoeff(), 0.0);
  Eigen::VectorXd bad = rest;
  bad[1] = 0.0;
  EXPECT_NE(ErrorOf([&] { CheckRestLengths(a.muscles, bad, "muscles.json"); }).find("muscle 'a_R'"),
            std::string::npos);
}

TEST(Muscles, LengthEvaluatorMatchesFullMeshLengths) {
  const Actor a = TinyActor();
  const CurveLengthEvaluator eval(a.muscles, a.neutral.faces);
  Eigen::MatrixX3d V = a.neutral.vertices;
  for (int v = 0; v < V.rows(); ++v) V.row(v) += Eigen::RowVector3d(0.3 * std::sin(v), 0.2 * std::cos(3.0 * v), 0.1 * v);
  const Eigen::VectorXd full = CurveLengths(a.muscles, V, a.neutral.faces);
  const Eigen::VectorXd local = eval.Lengths(V);
  ASSERT_EQ(local.size(), full.size());
  EXPECT_LT((local - full).cwiseAbs().maxCoeff(), 1e-12 * full.cwiseAbs().maxCoeff());
  std::vector<float> rows(3 * V.rows());
  for (int v = 0; v < V.rows(); ++v)
    for (int k = 0; k < 3; ++k) rows[3 * v + k] = float(V(v, k));
  Eigen::MatrixX3d Vf(V.rows(), 3);
  for (int v = 0; v < V.rows(); ++v)
    for (int k = 0; k < 3; ++k) Vf(v, k) = rows[3 * v + k];
  EXPECT_LT((eval.Lengths(rows.data()) - CurveLengths(a.muscles, Vf, a.neutral.faces)).cwiseAbs().maxCoeff(),
            1e-12 * full.cwiseAbs().maxCoeff());
}

TEST(Actor, BadFilesNameFileAndField) {
  testing::TempDir tmp;
  WriteActor(tmp.path(), TinyActor());
  const std::string actor_json = tmp.File("actor.json");
  const Json good = ReadJson(actor_json);
  auto with = [&](const std::function<void(Json&)>& edit) {
    Json j = good;
    edit(j);
    WriteJson(actor_json, j);
    return ErrorOf([&] { ReadActor(tmp.path()); });
  };
  EXPECT_NE(with([](Json& j) { j.erase("face_mask"); }).find("actor.json.face_mask: missing field"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["version"] = 9; }).find("version 9 is not supported"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["format"] = "sinew.other"; }).find("expected \"sinew.actor\""), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["vertex_count"] = 3; }).find("actor.json.vertex_count"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["face_mask"][0] = 999; }).find("face_mask[0]: expected a vertex id"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["landmarks"] = {1, 2}; }).find("68 vertex ids"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["parts"][0]["joint"] = "nose"; }).find("parts[0].joint"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["units"] = "cm"; }).find("units"), std::string::npos);
  WriteJson(actor_json, good);
  // NaN vertices in the neutral.
  WriteFileAtomic(tmp.File("neutral.obj"), "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  const std::string e = ErrorOf([&] { ReadActor(tmp.path()); });
  EXPECT_NE(e.find("neutral.obj"), std::string::npos) << e;
}

TEST(Muscles, BadFiles) {
  testing::TempDir tmp;
  WriteMuscles(tmp.File("m.json"), TinyActor().muscles);
  const Json good = ReadJson(tmp.File("m.json"));
  auto with = [&](const std::function<void(Json&)>& edit) {
    Json j = good;
    edit(j);
    WriteJson(tmp.File("m.json"), j);
    return ErrorOf([&] { ReadMuscles(tmp.File("m.json"), 18); });
  };
  EXPECT_NE(with([](Json& j) { j["muscles"][0]["region"] = "middle"; }).find("muscles[0]"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["muscles"][0]["points"][1]["triangle"] = 40; }).find("points[1].triangle"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["muscles"][1]["points"][0]["barycentric"] = {0.5, 0.5, 0.5}; }).find("barycentric"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["muscles"][1]["name"] = "a_L"; }).find("unique"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["muscles"][0]["mirror"] = "zz"; }).find("mirror 'zz'"), std::string::npos);
  EXPECT_NE(with([](Json& j) { j["muscles"][0]["points"].erase(1); j["muscles"][0]["points"].erase(1); }).find("at least 2"), std::string::npos);
}

TEST(Dataset, RoundTripAndBadFiles) {
  testing::TempDir tmp;
  DatasetIndex index;
  index.num_vertices = 5;
  index.clips = {{"c0", 60.0, 2, "rom"}};
  WriteDatasetIndex(tmp.path(), index);
  EXPECT_EQ(ReadDatasetIndex(tmp.path()).clips[0].name, "c0");
  ClipMeshes m;
  m.num_frames = 2;
  m.num_vertices = 5;
  m.data.assign(30, 1.5f);
  WriteClipMeshes(tmp.File("meshes.npy"), m);
  EXPECT_EQ(ReadClipMeshes(tmp.File("meshes.npy"), 5, 2).data, m.data);
  // Wrong vertex count, wrong frame count, wrong dtype, NaN, truncation.
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("meshes.npy"), 6); }).find("expected shape (*, 6, 3)"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("meshes.npy"), 5, 3); }).find("meshes.npy"), std::string::npos);
  WriteNpy(tmp.File("int.npy"), MakeNpy({2, 5, 3}, std::vector<int32_t>(30, 1)));
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("int.npy"), 5); }).find("expected float32 or float64"), std::string::npos);
  m.data[7] = std::nanf("");
  WriteClipMeshes(tmp.File("nan.npy"), m);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("nan.npy"), 5); }).find("nan.npy: non-finite value (NaN or Inf) at index [0,2,1]"), std::string::npos);
  const std::string bytes = ReadFileToString(tmp.File("meshes.npy"));
  WriteFileAtomic(tmp.File("cut.npy"), bytes.substr(0, bytes.size() - 7));
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("cut.npy"), 5); }).find("cut.npy: truncated NPY data"), std::string::npos);
  // The buffered reader: the same data and the same errors, storage reused.
  ClipMeshes buffer;
  buffer.data.assign(100, 0.0f);
  ReadClipMeshes(tmp.File("meshes.npy"), 5, 2, &buffer);
  m.data[7] = 1.5f;
  EXPECT_EQ(buffer.data, m.data);
  EXPECT_EQ(buffer.num_frames, 2);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("meshes.npy"), 6, -1, &buffer); }).find("expected shape (*, 6, 3)"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("int.npy"), 5, -1, &buffer); }).find("expected float32 or float64"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("nan.npy"), 5, -1, &buffer); }).find("nan.npy: non-finite value (NaN or Inf) at index [0,2,1]"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("cut.npy"), 5, -1, &buffer); }).find("cut.npy: truncated NPY data"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadClipMeshes(tmp.File("absent.npy"), 5, -1, &buffer); }).find("absent.npy"), std::string::npos);
  // Poses: missing fields and bad lengths.
  PoseTrack p;
  p.frames.resize(2);
  WritePoses(tmp.File("poses.json"), p);
  Json j = ReadJson(tmp.File("poses.json"));
  j["frames"][1].erase("eye_left");
  WriteJson(tmp.File("poses.json"), j);
  EXPECT_NE(ErrorOf([&] { ReadPoses(tmp.File("poses.json")); }).find("frames[1].eye_left: missing field"), std::string::npos);
  j["frames"][1]["eye_left"] = {1, 2, 3};
  WriteJson(tmp.File("poses.json"), j);
  EXPECT_NE(ErrorOf([&] { ReadPoses(tmp.File("poses.json")); }).find("an array of 2 numbers"), std::string::npos);
  // Dataset index: duplicate clip names, zero frames.
  Json d = ReadJson(tmp.File("dataset.json"));
  d["clips"].push_back(d["clips"][0]);
  WriteJson(tmp.File("dataset.json"), d);
  EXPECT_NE(ErrorOf([&] { ReadDatasetIndex(tmp.path()); }).find("clips[1].name"), std::string::npos);
}

}  // namespace
}  // namespace sinew
