#include "capture/shot_import.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "capture/c3d.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "core/file.h"
#include "core/json.h"
#include "core/media.h"
#include "core/mesh.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

// ---------------------------------------------------------------------------------------------
// A small actor package (actor.json naming the neutral, neutral.obj, markers.json) and a
// performance on it: a dome-shaped face 150 mm wide facing +Z, 40 markers (4 stable, on the
// upper face), the non-stable markers moving a few mm, the whole head moving rigidly in the rig.

struct TestActor {
  std::string dir, markers_path;
  MarkerLayout layout;
  Eigen::MatrixX3d neutral;  // layout evaluated on the neutral
};

TestActor MakeTestActor(const std::string& dir) {
  TestActor a;
  a.dir = dir;
  MakeDirectories(dir);
  TriMesh mesh;
  const int n = 16;
  mesh.vertices.resize(n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = -75 + 150.0 * j / (n - 1), y = -95 + 190.0 * i / (n - 1);
      mesh.vertices.row(i * n + j) << x, y, 90 - (x * x + y * y) / 300;
    }
  }
  mesh.faces.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = 0; j + 1 < n; ++j) {
      const int v = i * n + j;
      mesh.faces.row(f++) << v, v + 1, v + n + 1;
      mesh.faces.row(f++) << v, v + n + 1, v + n;
    }
  }
  WriteMesh(JoinPath(dir, "neutral.obj"), mesh);
  const TriMesh neutral_mesh = ReadMesh(JoinPath(dir, "neutral.obj"));
  Random rng(5);
  for (int m = 0; m < 40; ++m) {
    MarkerDefinition d;
    const bool stable = m < 4;
    d.name = stable ? "stable_" + std::to_string(m) : "m" + std::to_string(m);
    d.stable = stable;
    d.region = stable ? "stable" : "cheek";
    // Stable markers on the upper rows (forehead), spread across the width.
    const int row = stable ? n - 3 + (m % 2) : 1 + rng.UniformInt(n - 3);
    const int col = stable ? 1 + m * 4 : rng.UniformInt(n - 1);
    d.surface.triangle = 2 * (row * (n - 1) + std::min(col, n - 2));
    const double u = rng.Uniform(0.1, 0.5), v = rng.Uniform(0.1, 0.4);
    d.surface.barycentric = Eigen::Vector3d(1 - u - v, u, v);
    a.layout.markers.push_back(d);
  }
  a.markers_path = JoinPath(dir, "markers.json");
  WriteMarkerLayout(a.markers_path, a.layout);
  Json actor = MakeJsonDocument("sinew.actor", 1);
  actor["files"] = {{"neutral", "neutral.obj"}, {"markers", "markers.json"}};
  WriteJson(JoinPath(dir, "actor.json"), actor);
  a.neutral = a.layout.Evaluate(neutral_mesh.vertices, neutral_mesh.faces);
  return a;
}

// Per frame: the markers in head space (neutral + expression) and in the rig (moved head).
struct Performance {
  std::vector<Eigen::MatrixX3d> head, rig;
  std::vector<Rigid3d> head_from_rig;
};

Performance MakePerformance(const TestActor& a, int frames) {
  Performance p;
  for (int f = 0; f < frames; ++f) {
    Eigen::MatrixX3d head = a.neutral;
    for (int m = 0; m < a.layout.size(); ++m) {
      if (a.layout.markers[m].stable) continue;
      head.row(m) += Eigen::RowVector3d(std::sin(0.3 * f + m), std::cos(0.2 * f + 2 * m),
                                        0.5 * std::sin(0.1 * f * m));
    }
    const Rigid3d rig_from_head = Rigid3d::FromAxisAngle(
        Eigen::Vector3d(0.1 * std::sin(0.2 * f), 0.3 * std::cos(0.1 * f), 0.05 * f / frames),
        Eigen::Vector3d(200 + 10 * f, -30 + f, 1500 - 3 * f));
    p.head.push_back(head);
    p.rig.push_back(rig_from_head.Apply(head));
    p.head_from_rig.push_back(rig_from_head.Inverse());
  }
  return p;
}

// The studio's labels: our marker name upper-cased with a prefix.
std::string StudioLabel(const std::string& marker) {
  std::string s = "FACE_" + marker;
  for (char& c : s) c = char(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

MarkerNameMap MapFor(const TestActor& a) {
  MarkerNameMap map;
  for (const MarkerDefinition& d : a.layout.markers) map.map[StudioLabel(d.name)] = d.name;
  return map;
}

// A studio file: rig-space markers in source axes (p_source = A^-1 p_sinew) and `units`.
Tracks3d StudioTracks(const TestActor& a,
                      const std::vector<Eigen::MatrixX3d>& frames,
                      const Eigen::Matrix3d& A,
                      double mm_per_unit,
                      int first_frame = 1) {
  std::vector<std::string> labels;
  for (const MarkerDefinition& d : a.layout.markers) labels.push_back(StudioLabel(d.name));
  Tracks3d t;
  t.fps = 120;
  t.first_frame = first_frame;
  t.Resize(int(frames.size()), labels);
  const Eigen::Matrix3d inverse = A.transpose();  // signed permutation
  for (int f = 0; f < int(frames.size()); ++f) {
    for (int m = 0; m < a.layout.size(); ++m) {
      if ((f + m) % 17 == 3) continue;  // gaps
      t.Set(f, m, inverse * frames[f].row(m).transpose() / mm_per_unit, 0.0);
    }
  }
  return t;
}

MarkerImportOptions Options(const std::string& out,
                            const std::string& tracks,
                            const std::string& map,
                            const TestActor& a) {
  MarkerImportOptions o;
  o.out_dir = out;
  o.tracks_path = tracks;
  o.name_map_path = map;
  o.layout_path = a.markers_path;
  o.threads = 1;
  return o;
}

// Largest |a - b| over valid samples of equal layouts; fails when validity differs.
double MaxDifference(const Tracks3d& a, const Tracks3d& b) {
  EXPECT_EQ(a.markers, b.markers);
  EXPECT_EQ(a.num_frames(), b.num_frames());
  double d = 0;
  for (int f = 0; f < std::min(a.num_frames(), b.num_frames()); ++f) {
    for (int m = 0; m < std::min(a.num_markers(), b.num_markers()); ++m) {
      EXPECT_EQ(a.Valid(f, m), b.Valid(f, m)) << f << " " << m;
      if (a.Valid(f, m) && b.Valid(f, m))
        d = std::max(d, (a.Position(f, m) - b.Position(f, m)).cwiseAbs().maxCoeff());
    }
  }
  return d;
}

// The expected import: layout order, sinew axes, mm, the studio file's validity.
Tracks3d Expected(const TestActor& a,
                  const std::vector<Eigen::MatrixX3d>& frames,
                  const Tracks3d& studio,
                  const Eigen::Matrix3d& A,
                  double mm_per_unit) {
  Tracks3d t;
  t.fps = studio.fps;
  t.first_frame = studio.first_frame;
  t.Resize(studio.num_frames(), a.layout.Names());
  for (int f = 0; f < t.num_frames(); ++f) {
    for (int m = 0; m < t.num_markers(); ++m) {
      if (studio.Valid(f, m)) t.Set(f, m, frames[f].row(m).transpose(), 0.0);
    }
  }
  return t;
}

TEST(ShotImport, NominalC3dWithForeignLabels) {
  testing::TempDir tmp;
  const TestActor actor = MakeTestActor(tmp.File("actor"));
  const Performance perf = MakePerformance(actor, 30);
  const Eigen::Matrix3d A = ParseAxes("x,z,-y");
  // Positions float-representable in the source file, so they come back exactly.
  Tracks3d studio = StudioTracks(actor, perf.rig, A, 1.0);
  WriteC3d(tmp.File("take.c3d"), studio);
  studio = ReadC3d(tmp.File("take.c3d"));
  WriteMarkerNameMap(tmp.File("map.json"), MapFor(actor));
  MarkerImportOptions o =
      Options(tmp.File("shot"), tmp.File("take.c3d"), tmp.File("map.json"), actor);
  o.axes = "x,z,-y";
  const MarkerImportSummary s = ImportMarkers(o);
  EXPECT_EQ(s.units, "mm");
  EXPECT_EQ(s.file_units, "mm");
  EXPECT_EQ(s.fps, 120);
  EXPECT_EQ(s.markers, 40);
  EXPECT_EQ(s.frame_count, 30);
  EXPECT_TRUE(s.unmapped_labels.empty());
  EXPECT_TRUE(s.missing.empty());
  EXPECT_TRUE(s.stabilized);
  ASSERT_TRUE(s.median_stable_rms_mm.has_value());
  EXPECT_LT(*s.median_stable_rms_mm, 1e-3);
  ASSERT_TRUE(s.scale_ratio.has_value());
  EXPECT_NEAR(*s.scale_ratio, 1.0, 0.05);

  // The shot: what sinew solve reads.
  const ShotInfo shot = ReadShot(tmp.File("shot"));
  EXPECT_EQ(shot.fps, 120);
  EXPECT_EQ(shot.first_frame, 1);
  EXPECT_EQ(shot.frame_count, 30);
  EXPECT_EQ(shot.markers3d, "markers3d.c3d");
  EXPECT_EQ(ReadMarkerLayout(shot.Path(shot.markers)).Names(), actor.layout.Names());
  // Rig space: exactly the source markers, relabelled, in sinew's axes.
  const Tracks3d rig = ReadC3d(shot.Path("markers3d.c3d"));
  Tracks3d expected = studio;
  expected.markers = actor.layout.Names();
  for (int f = 0; f < expected.num_frames(); ++f) {
    for (int m = 0; m < expected.num_markers(); ++m) {
      if (expected.Valid(f, m))
        expected.Set(f, m, A * studio.Position(f, m), studio.residual(f, m));
    }
  }
  EXPECT_EQ(MaxDifference(rig, expected), 0.0);
  EXPECT_EQ(rig.fps, 120);
  EXPECT_EQ(rig.first_frame, 1);
  // Head space: the performance without the head's motion (float precision of the file).
  const Tracks3d head = ReadC3d(shot.Path("markers_head.c3d"));
  EXPECT_LT(MaxDifference(head, Expected(actor, perf.head, studio, A, 1.0)), 2e-3);
  const StabilizationResult hfr = ReadHeadFromRig(shot.Path("head_from_rig.json"));
  ASSERT_EQ(hfr.num_frames(), 30);
  for (int f = 0; f < 30; ++f) {
    EXPECT_LT((hfr.head_from_rig[f].translation - perf.head_from_rig[f].translation).norm(), 0.01);
  }
  const Json report = ReadJson(shot.Path("shot_import_report.json"));
  EXPECT_EQ(report["format"], "sinew.shot_import_report");
  EXPECT_EQ(report["kind"], "markers");
  EXPECT_EQ(report["markers"].size(), 40u);
  EXPECT_EQ(report["units"]["used"], "mm");
  EXPECT_TRUE(report["unmapped_labels"].empty());
}

// The same markers written in cm and in m come back in mm to float precision.
TEST(ShotImport, CentimetresAndMetres) {
  testing::TempDir tmp;
  const TestActor actor = MakeTestActor(tmp.File("actor"));
  const Performance perf = MakePerformance(actor, 12);
  WriteMarkerNameMap(tmp.File("map.json"), MapFor(actor));
  const Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  for (const char* units : {"cm", "m"}) {
    SCOPED_TRACE(units);
    const double mm = std::string(units) == "cm" ? 10 : 1000;
    const Tracks3d studio = StudioTracks(actor, perf.head, A, 1.0);
    C3dWriteOptions w;
    w.units = units;
    WriteC3d(tmp.File("take.c3d"), studio, w);  // numbers in cm or m, POINT:UNITS says so
    MarkerImportOptions o =
        Options(tmp.File("shot"), tmp.File("take.c3d"), tmp.File("map.json"), actor);
    o.space = MarkerSpace::kHead;
    const MarkerImportSummary s = ImportMarkers(o);
    EXPECT_EQ(s.file_units, units);
    const Tracks3d got = ReadC3d(tmp.File("shot/markers_head.c3d"));
    const double d = MaxDifference(got, Expected(actor, perf.head, studio, A, mm));
    // Two float roundings (the studio file, the shot's) of values up to ~100 mm.
    EXPECT_LT(d, 3e-5);
    std::printf("[ units    ] %s file: largest difference %.2g mm after conversion\n", units, d);
    // Also declared: agreeing is fine.
    o.units = units;
    EXPECT_NO_THROW(ImportMarkers(o));
  }
  // TRC: its header's Units.
  {
    Tracks3d trc = StudioTracks(actor, perf.head, A, 1.0);
    WriteTrc(tmp.File("take.trc"), trc);
    MarkerImportOptions o =
        Options(tmp.File("trc_shot"), tmp.File("take.trc"), tmp.File("map.json"), actor);
    o.space = MarkerSpace::kHead;
    const MarkerImportSummary s = ImportMarkers(o);
    EXPECT_EQ(s.file_units, "mm");
    // The shot's C3D stores float32: within half a float step of values up to ~100 mm.
    EXPECT_LT(MaxDifference(ReadC3d(tmp.File("trc_shot/markers_head.c3d")),
                            Expected(actor, perf.head, trc, A, 1.0)),
              4e-6);
  }
}

TEST(ShotImport, UnitsAndRateMustAgreeWithTheFile) {
  testing::TempDir tmp;
  const TestActor actor = MakeTestActor(tmp.File("actor"));
  const Performance perf = MakePerformance(actor, 8);
  WriteMarkerNameMap(tmp.File("map.json"), MapFor(actor));
  WriteC3d(tmp.File("mm.c3d"), StudioTracks(actor, perf.head, Eigen::Matrix3d::Identity(), 1.0));
  MarkerImportOptions o =
      Options(tmp.File("shot"), tmp.File("mm.c3d"), tmp.File("map.json"), actor);
  o.space = MarkerSpace::kHead;
  o.units = "cm";
  EXPECT_INPUT_ERROR(ImportMarkers(o), "POINT:UNITS says mm, --units says cm");
  EXPECT_FALSE(FileExists(tmp.File("shot")));
  // Forced, the numbers are read as cm: ten times the actor's size.
  o.force_units = true;
  EXPECT_INPUT_ERROR(ImportMarkers(o), "the units are wrong");
  EXPECT_FALSE(FileExists(tmp.File("shot")));
  // A file whose POINT:UNITS is wrong: mm numbers labelled m.
  {
    Tracks3d t = StudioTracks(actor, perf.head, Eigen::Matrix3d::Identity(), 1.0);
    t.xyz *= 1000;  // written /1000 with units m: the numbers stay mm
    C3dWriteOptions w;
    w.units = "m";
    WriteC3d(tmp.File("mislabelled.c3d"), t, w);
    MarkerImportOptions m =
        Options(tmp.File("shot"), tmp.File("mislabelled.c3d"), tmp.File("map.json"), actor);
    m.space = MarkerSpace::kHead;
    EXPECT_INPUT_ERROR(ImportMarkers(m), "times as wide as on the actor's neutral");
    EXPECT_INPUT_ERROR(ImportMarkers(m), "the units are wrong (POINT:UNITS: m)");
    EXPECT_FALSE(FileExists(tmp.File("shot")));
    // Forcing mm reads them right.
    m.units = "mm";
    m.force_units = true;
    const MarkerImportSummary s = ImportMarkers(m);
    EXPECT_EQ(s.units, "mm");
    ASSERT_TRUE(s.scale_ratio.has_value());
    EXPECT_NEAR(*s.scale_ratio, 1.0, 0.05);
  }
  // Rate.
  o = Options(tmp.File("shot2"), tmp.File("mm.c3d"), tmp.File("map.json"), actor);
  o.space = MarkerSpace::kHead;
  o.fps = 60;
  EXPECT_INPUT_ERROR(ImportMarkers(o), "the file's rate is 120 fps, --fps says 60");
  o.force_fps = true;
  EXPECT_EQ(ImportMarkers(o).fps, 60);
  EXPECT_EQ(ReadShot(tmp.File("shot2")).fps, 60);
  EXPECT_EQ(ReadC3d(tmp.File("shot2/markers_head.c3d")).fps, 60);
  // Options.
  o.units = "inch";
  EXPECT_INPUT_ERROR(o.Check(), "--units");
  o.units = "";
  o.force_units = true;
  EXPECT_INPUT_ERROR(o.Check(), "--force-units: needs --units");
}

TEST(ShotImport, UnmappedAndMissingLabels) {
  testing::TempDir tmp;
  const TestActor actor = MakeTestActor(tmp.File("actor"));
  const Performance perf = MakePerformance(actor, 8);
  Tracks3d studio = StudioTracks(actor, perf.rig, Eigen::Matrix3d::Identity(), 1.0);
  // One studio label the map does not know, one it ignores, one mapped label absent.
  studio.markers[10] = "HEAD_TOP";
  studio.markers[11] = "CALIB_WAND";
  WriteC3d(tmp.File("take.c3d"), studio);
  MarkerNameMap map = MapFor(actor);
  map.ignore.insert("CALIB_WAND");
  WriteMarkerNameMap(tmp.File("map.json"), map);
  MarkerImportOptions o =
      Options(tmp.File("shot"), tmp.File("take.c3d"), tmp.File("map.json"), actor);
  const std::string error = testing::ErrorOf([&] { ImportMarkers(o); });
  EXPECT_NE(error.find("neither mapped nor ignored: HEAD_TOP"), std::string::npos) << error;
  EXPECT_NE(error.find("missing from the file: FACE_M10 (-> m10), FACE_M11 (-> m11)"),
            std::string::npos)
      << error;
  EXPECT_EQ(error.find("CALIB_WAND"), std::string::npos) << error;
  EXPECT_NE(error.find("--allow-missing"), std::string::npos) << error;
  EXPECT_FALSE(FileExists(tmp.File("shot")));
  // Allowed: imported without them, and the report lists them.
  o.allow_missing = true;
  const MarkerImportSummary s = ImportMarkers(o);
  EXPECT_EQ(s.markers, 38);
  EXPECT_EQ(s.unmapped_labels, std::vector<std::string>{"HEAD_TOP"});
  EXPECT_EQ(s.ignored_labels, std::vector<std::string>{"CALIB_WAND"});
  ASSERT_EQ(s.missing.size(), 2u);
  const Json report = ReadJson(tmp.File("shot/shot_import_report.json"));
  EXPECT_EQ(report["unmapped_labels"], Json::array({"HEAD_TOP"}));
  EXPECT_EQ(report["ignored_labels"], Json::array({"CALIB_WAND"}));
  EXPECT_EQ(report["missing_labels"][0]["label"], "FACE_M10");
  EXPECT_EQ(report["missing_labels"][0]["marker"], "m10");
  EXPECT_EQ(ReadC3d(tmp.File("shot/markers_head.c3d")).num_markers(), 38);

  // A map target that is not a marker of the layout.
  map = MapFor(actor);
  map.map["FACE_M5"] = "nose_tip_x";
  WriteMarkerNameMap(tmp.File("bad_map.json"), map);
  o = Options(tmp.File("shot3"), tmp.File("take.c3d"), tmp.File("bad_map.json"), actor);
  EXPECT_INPUT_ERROR(ImportMarkers(o),
                     "bad_map.json.map.FACE_M5: 'nose_tip_x' is not a marker of the layout");
  EXPECT_FALSE(FileExists(tmp.File("shot3")));
}

TEST(ShotImport, SpaceAxesAndFrames) {
  testing::TempDir tmp;
  const TestActor actor = MakeTestActor(tmp.File("actor"));
  const Performance perf = MakePerformance(actor, 20);
  WriteMarkerNameMap(tmp.File("map.json"), MapFor(actor));
  WriteC3d(tmp.File("rig.c3d"), StudioTracks(actor, perf.rig, Eigen::Matrix3d::Identity(), 1.0));
  // Rig-space markers declared head space: the stable markers are far from the neutral.
  MarkerImportOptions o =
      Options(tmp.File("shot"), tmp.File("rig.c3d"), tmp.File("map.json"), actor);
  o.space = MarkerSpace::kHead;
  EXPECT_INPUT_ERROR(ImportMarkers(o), "not in the actor's head space");
  // A mirroring axis order cannot be stabilised.
  o.space = MarkerSpace::kRig;
  o.axes = "-x,y,z";
  EXPECT_INPUT_ERROR(ImportMarkers(o), "(it mirrors the data)");
  o.axes = "x,y";
  EXPECT_INPUT_ERROR(ImportMarkers(o), "--axes 'x,y'");
  EXPECT_FALSE(FileExists(tmp.File("shot")));
  // A frame range.
  o.axes = "x,y,z";
  o.first_frame = 5;
  o.frame_count = 10;
  const MarkerImportSummary s = ImportMarkers(o);
  EXPECT_EQ(s.first_frame, 5);
  const Tracks3d head = ReadC3d(tmp.File("shot/markers_head.c3d"));
  EXPECT_EQ(head.first_frame, 5);
  EXPECT_EQ(head.num_frames(), 10);
  o.first_frame = 15;
  EXPECT_INPUT_ERROR(ImportMarkers(o), "frames 15..24 are not all in the file (frames 1..20)");
  // Rig space without the actor's neutral.
  MakeDirectories(tmp.File("bare"));
  WriteMarkerLayout(tmp.File("bare/markers.json"), actor.layout);
  o = Options(tmp.File("shot4"), tmp.File("rig.c3d"), tmp.File("map.json"), actor);
  o.layout_path = tmp.File("bare/markers.json");
  EXPECT_INPUT_ERROR(ImportMarkers(o), "has no actor.json");
  o.space = MarkerSpace::kHead;
  const MarkerImportSummary bare = ImportMarkers(o);
  EXPECT_FALSE(bare.neutral_found);
  // Without the neutral nothing is checked against it: absent in the summary, null in the report
  // (never a sentinel -1).
  EXPECT_FALSE(bare.scale_ratio.has_value());
  EXPECT_FALSE(bare.median_stable_rms_mm.has_value());
  const Json report = ReadJson(tmp.File("shot4/shot_import_report.json"));
  EXPECT_TRUE(report["checks"]["scale_ratio"].is_null()) << report["checks"];
  EXPECT_TRUE(report["checks"]["median_stable_rms_mm"].is_null()) << report["checks"];
}

TEST(ShotImport, AxesParse) {
  const Eigen::Matrix3d A = ParseAxes("x,z,-y");
  EXPECT_EQ(A * Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 3, -2));
  EXPECT_EQ(A.determinant(), 1.0);
  EXPECT_EQ(ParseAxes(" -X , y , +z ").determinant(), -1.0);
  for (const char* bad : {"x,x,y", "x,y", "x,y,z,x", "w,y,z", "x,y,zz", ""}) {
    EXPECT_INPUT_ERROR(ParseAxes(bad), "--axes");
  }
}

TEST(ShotImport, NameMapFile) {
  testing::TempDir tmp;
  MarkerNameMap m;
  m.map = {{"LBRO", "brow_l"}, {"RBRO", "brow_r"}};
  m.ignore = {"WAND"};
  WriteMarkerNameMap(tmp.File("map.json"), m);
  const MarkerNameMap r = ReadMarkerNameMap(tmp.File("map.json"));
  EXPECT_EQ(r.map, m.map);
  EXPECT_EQ(r.ignore, m.ignore);
  const auto write = [&](const std::string& text) {
    std::ofstream(tmp.File("bad.json")) << text;
    return tmp.File("bad.json");
  };
  const std::string head = R"({"format": "sinew.marker_name_map", "version": 1, )";
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": {"A": "a", "A": "b"}})")),
                     "key 'A' appears twice");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": {"A": "a", "B": "a"}})")),
                     "labels 'A' and 'B' both map onto marker 'a'");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": {"A": "a"}, "ignore": ["A"]})")),
                     "bad.json.ignore[0]: label 'A' is both mapped");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": {}})")), "bad.json.map");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": {"A": 3}})")), "bad.json.map.A");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": []})")), "bad.json.map");
  EXPECT_INPUT_ERROR(
      ReadMarkerNameMap(write(R"({"format": "sinew.markers", "version": 1, "map": {}})")),
      "sinew.marker_name_map");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(write(head + R"("map": {"A": "a"},)")), "bad.json");
  EXPECT_INPUT_ERROR(ReadMarkerNameMap(tmp.File("none.json")), "none.json: no such file");
}

// The c3d.org sample (gait markers): every label mapped onto a layout of the same names.
TEST(ShotImport, RealC3dSample) {
  const std::string shared = testing::SharedDataDir();
  const std::string path = shared + "/c3d/sample01/Eb015pr.c3d";
  if (shared.empty() || !FileExists(path)) GTEST_SKIP() << "shared sample data not present";
  testing::TempDir tmp;
  const Tracks3d file = ReadC3d(path);
  MarkerLayout layout;
  MarkerNameMap map;
  for (const std::string& label : file.markers) {
    MarkerDefinition d;
    d.name = "sinew_" + label;
    layout.markers.push_back(d);
    map.map[label] = d.name;
  }
  WriteMarkerLayout(tmp.File("markers.json"), layout);
  WriteMarkerNameMap(tmp.File("map.json"), map);
  MarkerImportOptions o;
  o.out_dir = tmp.File("shot");
  o.tracks_path = path;
  o.name_map_path = tmp.File("map.json");
  o.layout_path = tmp.File("markers.json");
  o.space = MarkerSpace::kHead;
  o.units = "mm";
  const MarkerImportSummary s = ImportMarkers(o);
  EXPECT_EQ(s.markers, 26);
  EXPECT_EQ(s.frame_count, 450);
  EXPECT_EQ(s.first_frame, 1);
  EXPECT_EQ(s.fps, 50);
  const Tracks3d got = ReadC3d(tmp.File("shot/markers_head.c3d"));
  EXPECT_EQ(got.num_markers(), 26);
  EXPECT_EQ(got.num_frames(), 450);
  EXPECT_EQ(got.NumValid(), file.NumValid());
  std::printf(
      "[ sample   ] %s: %d markers, %d frames at %g fps, %ld valid samples, units %s (%s)\n",
      path.c_str(), s.markers, s.frame_count, s.fps, s.valid_samples, s.units.c_str(),
      s.file_units.empty() ? "declared" : "the file's");
}

// ---------------------------------------------------------------------------------------------
// Footage.

Calibration TestCalibration(int width, int height) {
  Calibration c;
  for (const char* name : {"left", "right", "spare"}) {
    Camera cam;
    cam.name = name;
    cam.model = CameraModel::kOpenCV;
    cam.width = width;
    cam.height = height;
    cam.fx = cam.fy = 40;
    cam.cx = width / 2.0;
    cam.cy = height / 2.0;
    cam.distortion = {-0.1, 0.01, 0.001, -0.002, 0.0};
    cam.cam_from_rig = Rigid3d::FromAxisAngle(Eigen::Vector3d(0.1, c.cameras.size() * 0.2, 0),
                                              Eigen::Vector3d(30, 0, 0));
    c.cameras.push_back(cam);
  }
  return c;
}

// A frame whose pixels say its number (and the camera).
cv::Mat NumberedImage(int number, int camera, int width, int height, int type = CV_8UC1) {
  cv::Mat m(height, width, type, cv::Scalar::all(0));
  const double scale = type == CV_16UC1 ? 256 : 1;
  m.setTo(cv::Scalar::all((number * 7 + camera * 50) % 200 * scale));
  m.at<uint8_t>(0, 0) = 0;  // not flat, still one value per frame elsewhere
  return m;
}

int NumberOf(const cv::Mat& m, int camera) {
  const int v = m.depth() == CV_16U ? m.at<uint16_t>(1, 1) / 256 : m.at<uint8_t>(1, 1);
  for (int n = 0; n < 200; ++n) {
    if ((n * 7 + camera * 50) % 200 == v) return n;
  }
  return -1;
}

TEST(ShotImport, FootageFromPatternGlobAndOffsets) {
  testing::TempDir tmp;
  const int W = 32, H = 24;
  const Calibration calibration = TestCalibration(W, H);
  WriteCalibration(tmp.File("calibration.json"), calibration);
  // left: take_%03d.png numbered 5..16; right: a glob over unpadded names r9 .. r20 (natural
  // order, positions 0..11), 16-bit.
  MakeDirectories(tmp.File("left"));
  MakeDirectories(tmp.File("right"));
  for (int n = 5; n <= 16; ++n) {
    char name[64];
    std::snprintf(name, sizeof(name), "left/take_%03d.png", n);
    media::WriteImage(tmp.File(name), NumberedImage(n, 0, W, H));
  }
  for (int k = 0; k < 12; ++k) {
    media::WriteImage(tmp.File("right/r" + std::to_string(9 + k) + ".png"),
                NumberedImage(k, 1, W, H, CV_16UC1));
  }
  std::ofstream(tmp.File("right/notes.txt")) << "not a frame";
  FootageImportOptions o;
  o.out_dir = tmp.File("shot");
  o.calibration.path = tmp.File("calibration.json");
  // left: camera frames 5..16 -> shot frames 0..11; right: positions 0..11 -> shot -2..9.
  o.cameras = {ParseFootageSource("left=" + tmp.File("left/take_%03d.png") + "@5"),
               ParseFootageSource("right=" + tmp.File("right/r*.png") + "@2")};
  o.fps = 48;
  o.threads = 2;
  const FootageImportSummary s = ImportFootage(o);
  EXPECT_EQ(s.first_frame, 0);
  EXPECT_EQ(s.frame_count, 10);
  EXPECT_EQ(s.fps, 48);
  EXPECT_EQ(s.fps_source, "declared");
  EXPECT_EQ(s.unused_calibration_cameras, std::vector<std::string>{"spare"});
  ASSERT_EQ(s.cameras.size(), 2u);
  EXPECT_EQ(s.cameras[0].kind, FootageKind::kPattern);
  EXPECT_EQ(s.cameras[0].first_available, 5);
  EXPECT_EQ(s.cameras[1].kind, FootageKind::kGlob);
  EXPECT_EQ(s.cameras[1].bit_depth, 16);
  const ShotInfo shot = ReadShot(tmp.File("shot"));
  EXPECT_EQ(shot.first_frame, 0);
  EXPECT_EQ(shot.frame_count, 10);
  EXPECT_EQ(shot.fps, 48);
  EXPECT_EQ(shot.plates.at("left"), "plates/left/%06d.png");
  const Calibration written = ReadCalibration(shot.Path(shot.calibration));
  EXPECT_EQ(written.Names(), (std::vector<std::string>{"left", "right"}));
  EXPECT_EQ(written.Get("right").Intrinsics(), calibration.Get("right").Intrinsics());
  for (int f = 0; f < 10; ++f) {
    const cv::Mat left = media::ReadImage(shot.PlatePath("left", f), cv::IMREAD_UNCHANGED);
    const cv::Mat right = media::ReadImage(shot.PlatePath("right", f), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(left.empty());
    ASSERT_FALSE(right.empty());
    EXPECT_EQ(NumberOf(left, 0), f + 5) << f;
    EXPECT_EQ(NumberOf(right, 1), f + 2) << f;
    EXPECT_EQ(right.depth(), CV_16U);
    EXPECT_EQ(left.channels(), 1);
  }
  EXPECT_FALSE(FileExists(shot.PlatePath("left", 10)));
  EXPECT_EQ(ReadJson(shot.Path("shot_import_report.json"))["cameras"][1]["camera_frames_used"],
            Json::array({2, 11}));

  // A range: shot frames 3..6.
  o.first_frame = 3;
  o.frame_count = 4;
  const FootageImportSummary r = ImportFootage(o);
  EXPECT_EQ(r.first_frame, 3);
  EXPECT_EQ(
      NumberOf(media::ReadImage(ReadShot(tmp.File("shot")).PlatePath("left", 3), cv::IMREAD_UNCHANGED),
               0),
      8);
  EXPECT_FALSE(FileExists(ReadShot(tmp.File("shot")).PlatePath("left", 0)));
  // Past the right camera's frames.
  o.first_frame = 8;
  EXPECT_INPUT_ERROR(ImportFootage(o), "shot frames 8..11 are not all in every camera's footage");
  // Common frames starting before 0.
  o.first_frame.reset();
  o.frame_count = 0;
  o.cameras[0].offset = 7;
  EXPECT_INPUT_ERROR(ImportFootage(o), "start at shot frame -2");
  // A hole in a numbered sequence.
  o.cameras[0].offset = 5;
  std::remove(tmp.File("left/take_009.png").c_str());
  EXPECT_INPUT_ERROR(ImportFootage(o),
                     "take_009.png does not exist (camera frame 9, shot frame 4)");
  // Without a rate.
  o.fps = 0;
  EXPECT_INPUT_ERROR(ImportFootage(o), "give --fps");
}

TEST(ShotImport, FootageFromVideo) {
  testing::TempDir tmp;
  const int W = 64, H = 48;
  WriteCalibration(tmp.File("calibration.json"), TestCalibration(W, H));
  {
    media::VideoWriter video;
    ASSERT_TRUE(video.Open(tmp.File("left.avi"), media::Fourcc('M', 'J', 'P', 'G'), 30.0,
                           cv::Size(W, H), true));
    for (int n = 0; n < 15; ++n) {
      cv::Mat grey = NumberedImage(n, 0, W, H), colour;
      cv::cvtColor(grey, colour, cv::COLOR_GRAY2BGR);
      video.Write(colour);
    }
  }
  MakeDirectories(tmp.File("right"));
  for (int n = 0; n < 20; ++n) {
    cv::Mat colour(H, W, CV_8UC3, cv::Scalar(n * 5, 100, 200));  // colour stays colour
    media::WriteImage(tmp.File("right/" + std::to_string(n) + ".png"), colour);
  }
  FootageImportOptions o;
  o.out_dir = tmp.File("shot");
  o.calibration.path = tmp.File("calibration.json");
  o.cameras = {ParseFootageSource("left=" + tmp.File("left.avi") + "@3"),
               ParseFootageSource("right=" + tmp.File("right/%d.png"))};
  const FootageImportSummary s = ImportFootage(o);
  EXPECT_EQ(s.fps, 30);
  EXPECT_EQ(s.fps_source, "video");
  EXPECT_EQ(s.first_frame, 0);
  EXPECT_EQ(s.frame_count, 12);  // video frames 3..14
  EXPECT_EQ(s.cameras[0].kind, FootageKind::kVideo);
  EXPECT_EQ(s.cameras[0].available, 15);
  EXPECT_EQ(s.cameras[1].channels, 3);
  const ShotInfo shot = ReadShot(tmp.File("shot"));
  for (int f = 0; f < 12; ++f) {
    const cv::Mat left = media::ReadImage(shot.PlatePath("left", f), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(left.channels(), 1);  // grey video frames are written grey
    const cv::Mat crop = left(cv::Rect(8, 8, W - 16, H - 16));
    EXPECT_NEAR(cv::mean(crop)[0], (f + 3) * 7 % 200, 3.0) << f;
  }
  // A declared rate that contradicts the video.
  o.fps = 25;
  EXPECT_INPUT_ERROR(ImportFootage(o), "--fps 25 contradicts");
  o.force_fps = true;
  EXPECT_EQ(ImportFootage(o).fps_source, "declared (forced over the video's)");
}

TEST(ShotImport, FootageBadInputNamesWhatIsWrong) {
  testing::TempDir tmp;
  const int W = 32, H = 24;
  WriteCalibration(tmp.File("calibration.json"), TestCalibration(W, H));
  MakeDirectories(tmp.File("seq"));
  for (int n = 0; n < 4; ++n)
    media::WriteImage(tmp.File("seq/" + std::to_string(n) + ".png"), NumberedImage(n, 0, W, H));
  media::WriteImage(tmp.File("seq/4.png"), NumberedImage(4, 0, W + 2, H));
  FootageImportOptions o;
  o.out_dir = tmp.File("shot");
  o.calibration.path = tmp.File("calibration.json");
  o.fps = 30;
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/%d.png")),
               ParseFootageSource("centre=" + tmp.File("seq/%d.png"))};
  EXPECT_INPUT_ERROR(
      ImportFootage(o),
      "no camera called centre in the calibration (--camera names: left, centre; the calibration's "
      "cameras: left, right, spare)");
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/%d.png"))};
  EXPECT_INPUT_ERROR(ImportFootage(o),
                     "4.png: the image is 34x24, the calibration's camera 'left' is 32x24");
  EXPECT_FALSE(FileExists(tmp.File("shot")));
  o.frame_count = 4;
  o.out_dir = tmp.File("first_four");
  EXPECT_NO_THROW(ImportFootage(o));
  o.out_dir = tmp.File("shot");
  o.cameras = {ParseFootageSource("left=" + tmp.File("nothing/%d.png"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "no such folder");
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/*.jpg"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "no file matches");
  o.cameras = {ParseFootageSource("left=" + tmp.File("none.mov"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "none.mov: no such file");
  o.cameras = {ParseFootageSource("left=" + tmp.File("calibration.json"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "cannot open as a video");
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/%d_%d.png"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "more than one %d");
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/%s.png"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "expected one integer conversion");
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/%d.png")),
               ParseFootageSource("left=" + tmp.File("seq/%d.png"))};
  EXPECT_INPUT_ERROR(ImportFootage(o), "camera 'left' is given twice");
  o.cameras = {ParseFootageSource("left=" + tmp.File("seq/%d.png"))};
  o.calibration.path = tmp.File("missing.json");
  EXPECT_INPUT_ERROR(ImportFootage(o), "missing.json: no such file or folder");
  EXPECT_FALSE(FileExists(tmp.File("shot")));
}

TEST(ShotImport, CameraSourcesParse) {
  FootageSource s = ParseFootageSource("cam=a/b.mov@3");
  EXPECT_EQ(s.camera, "cam");
  EXPECT_EQ(s.path, "a/b.mov");
  EXPECT_EQ(s.offset, 3);
  s = ParseFootageSource("cam=take@2/%04d.png");
  EXPECT_EQ(s.path, "take@2/%04d.png");
  EXPECT_EQ(s.offset, 0);
  s = ParseFootageSource("cam=x.mov@-12");
  EXPECT_EQ(s.offset, -12);
  s = ParseFootageSource("cam=x.mov@v2");
  EXPECT_EQ(s.path, "x.mov@v2");
  for (const char* bad : {"noequals", "=x.mov", "cam=", "cam=@3"}) {
    EXPECT_INPUT_ERROR(ParseFootageSource(bad), "NAME=PATH_OR_PATTERN[@OFFSET]");
  }
}

// The same cameras from calibration.json, a COLMAP model (text, binary) and OpenCV YAML files.
TEST(ShotImport, CalibrationFormats) {
  testing::TempDir tmp;
  Calibration c = TestCalibration(640, 480);
  c.cameras.pop_back();
  WriteCalibration(tmp.File("calibration.json"), c);
  WriteColmapModel(tmp.File("colmap_text"), c);
  ColmapExportOptions binary;
  binary.format = ColmapFormat::kBinary;
  WriteColmapModel(tmp.File("colmap_bin"), c, binary);
  MakeDirectories(tmp.File("yaml"));
  for (const Camera& cam : c.cameras) WriteOpenCvYaml(tmp.File("yaml/" + cam.name + ".yml"), cam);
  struct Case {
    std::string path;
    CalibrationFormat expected;
  };
  for (const Case& k : {Case{tmp.File("calibration.json"), CalibrationFormat::kSinew},
                        Case{tmp.File("colmap_text"), CalibrationFormat::kColmap},
                        Case{tmp.File("colmap_bin"), CalibrationFormat::kColmap},
                        Case{tmp.File("yaml"), CalibrationFormat::kOpenCv},
                        Case{tmp.File("yaml/left.yml"), CalibrationFormat::kOpenCv}}) {
    SCOPED_TRACE(k.path);
    CalibrationImportOptions o;
    o.path = k.path;
    CalibrationFormat used;
    const Calibration r = ReadAnyCalibration(o, &used);
    EXPECT_EQ(used, k.expected);
    for (const Camera& cam : r.cameras) {
      const Camera& ref = c.Get(cam.name);
      EXPECT_EQ(cam.model, ref.model);
      EXPECT_EQ(cam.width, ref.width);
      for (size_t i = 0; i < ref.Intrinsics().size(); ++i)
        EXPECT_NEAR(cam.Intrinsics()[i], ref.Intrinsics()[i], 1e-9);
      EXPECT_LT((cam.cam_from_rig.rotation - ref.cam_from_rig.rotation).norm(), 1e-12);
      EXPECT_LT((cam.cam_from_rig.translation - ref.cam_from_rig.translation).norm(), 1e-9);
    }
    EXPECT_EQ(int(r.cameras.size()), k.path == tmp.File("yaml/left.yml") ? 1 : 2);
    // Declared formats that do not fit the path are refused.
    o.format = k.expected == CalibrationFormat::kSinew ? CalibrationFormat::kColmap
                                                       : CalibrationFormat::kSinew;
    EXPECT_THROW(ReadAnyCalibration(o), InputError);
  }
  CalibrationImportOptions o;
  o.path = tmp.path();
  EXPECT_INPUT_ERROR(ReadAnyCalibration(o), "give --calibration-format");
  EXPECT_INPUT_ERROR(CalibrationFormatFromString("vicon"),
                     "expected auto, sinew, colmap or opencv");
}

}  // namespace
}  // namespace sinew
