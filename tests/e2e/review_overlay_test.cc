// Review overlays against plates rendered from the same truth (synth/plates.h): the projected
// iris contours and teeth silhouettes must sit on the rendered edges (issue 6: within 0.5 px).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "review/overlay.h"
#include "synth/plates.h"
#include "synth/synth_face.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

const synth::SynthFace& Face() {
  static const synth::SynthFace face([] {
    synth::SynthFaceOptions o;
    o.vertices = 2000;
    o.seed = 11;
    return o;
  }());
  return face;
}

ReviewFrame TruthFrame(const synth::SynthFace& face, const ReviewScene& scene, const synth::FaceState& state,
                       const Rigid3d& head_from_rig) {
  ReviewFrame f;
  f.skin_in_head = face.Evaluate(state);
  const std::vector<Rigid3d> joints = face.JointTransforms(state);
  for (const RigidPart& p : scene.parts) f.part_from_rest.push_back(joints[int(p.joint)]);
  f.markers_in_head = face.actor().markers.Evaluate(f.skin_in_head, face.actor().neutral.faces);
  f.head_from_rig = head_from_rig;
  return f;
}

// A crop of `camera` (same lens, shifted principal point) centred on `centre_px`.
Camera Crop(const Camera& camera, const Eigen::Vector2d& centre_px, int width, int height) {
  Camera c = camera;
  c.width = width;
  c.height = height;
  c.cx -= centre_px.x() - width / 2.0;
  c.cy -= centre_px.y() - height / 2.0;
  return c;
}

// Bilinear sample of a CV_32FC1 plate at camera pixel (x, y) (centres at integers).
double Bilinear(const cv::Mat& m, double x, double y) {
  const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
  const double ax = x - x0, ay = y - y0;
  auto at = [&](int xx, int yy) {
    xx = std::clamp(xx, 0, m.cols - 1);
    yy = std::clamp(yy, 0, m.rows - 1);
    return double(m.at<float>(yy, xx));
  };
  return (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) + ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
}

// Signed distance (px) along `normal` from `p` to where the plate crosses halfway between its
// level on the inside (-normal) and outside; NaN when there is no single clean crossing.
double EdgeOffset(const cv::Mat& plate, const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double flat_from = 1.5) {
  const double reach = 3.0, step = 0.02;
  double in = 0, out = 0;
  int n = 0;
  for (double s = -reach; s <= -2.0 + 1e-9; s += step, ++n) {
    in += Bilinear(plate, p.x() + s * normal.x(), p.y() + s * normal.y());
    out += Bilinear(plate, p.x() - s * normal.x(), p.y() - s * normal.y());
  }
  in /= n;
  out /= n;
  if (std::abs(out - in) < 0.1) return NAN;
  // Both sides must be flat (no tooth gap, iris pattern jump or other edge within reach).
  for (double s = flat_from; s <= reach + 1e-9; s += 0.25) {
    if (std::abs(Bilinear(plate, p.x() - s * normal.x(), p.y() - s * normal.y()) - in) > 0.1 * std::abs(out - in) ||
        std::abs(Bilinear(plate, p.x() + s * normal.x(), p.y() + s * normal.y()) - out) > 0.1 * std::abs(out - in))
      return NAN;
  }
  const double mid = 0.5 * (in + out);
  double crossing = NAN;
  int crossings = 0;
  double prev = Bilinear(plate, p.x() - reach * normal.x(), p.y() - reach * normal.y()) - mid;
  for (double s = -reach + step; s <= reach + 1e-9; s += step) {
    const double v = Bilinear(plate, p.x() + s * normal.x(), p.y() + s * normal.y()) - mid;
    if ((prev < 0) != (v < 0)) {
      ++crossings;
      crossing = s - step * v / (v - prev);
    }
    prev = v;
  }
  return crossings == 1 ? crossing : NAN;
}

// True when every pixel within `radius` of p (camera px) holds a fragment of mesh `id`.
bool AllMesh(const FragmentBuffer& depth, const Eigen::Vector2d& p, double radius, int id) {
  for (int dy = -int(radius); dy <= int(radius); ++dy)
    for (int dx = -int(radius); dx <= int(radius); ++dx) {
      const int x = int(std::floor(p.x() + 0.5 + dx)), y = int(std::floor(p.y() + 0.5 + dy));
      if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return false;
      if (depth.mesh_id[depth.Index(x, y)] != id) return false;
    }
  return true;
}

int MeshAt(const FragmentBuffer& depth, const Eigen::Vector2d& p) {
  const int x = int(std::floor(p.x() + 0.5)), y = int(std::floor(p.y() + 0.5));
  if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return -2;
  return depth.mesh_id[depth.Index(x, y)];
}

struct EdgeStats {
  int samples = 0;
  double max_px = 0, sum_px = 0;
  void Add(double e) {
    ++samples;
    max_px = std::max(max_px, std::abs(e));
    sum_px += std::abs(e);
  }
  double mean() const { return samples ? sum_px / samples : 0; }
};

synth::PlateOptions SharpPlates() {
  synth::PlateOptions o;
  o.supersample = 8;
  o.noise_sigma = 0;
  return o;
}

// Iris contours of both eyes in every camera of the HMC rig, for a frame with turned eyes and
// helmet slip.
EdgeStats MeasureIris(double extra_yaw_rad) {
  const synth::SynthFace& face = Face();
  const ReviewScene scene = ReviewScene::FromActor(face.actor());
  const Calibration rig = synth::MakeHmcRig(face, 4, 720, 1280);
  synth::FaceState state = face.NeutralState();
  state.eye_left = Eigen::Vector2d(0.12, -0.06);
  state.eye_right = Eigen::Vector2d(0.10, -0.04);
  state.jaw = Eigen::Vector3d(0.3, 0.05, 0);
  const Rigid3d head_from_rig = Rigid3d::FromAxisAngle(Eigen::Vector3d(0.004, -0.003, 0.002), Eigen::Vector3d(0.4, -0.3, 0.2));
  const ReviewFrame truth = TruthFrame(face, scene, state, head_from_rig);
  ReviewFrame drawn = truth;
  for (int s = 0; s < 2; ++s) {
    // A wrong gaze for the negative control: turn the drawn eyes about their centres.
    const Eigen::Vector3d c = face.actor().joint_rest_positions[int(scene.parts[scene.eye[s]].joint)];
    const Eigen::Matrix3d R = YawPitchToRotation(extra_yaw_rad, 0.0);
    drawn.part_from_rest[scene.eye[s]] = truth.part_from_rest[scene.eye[s]] * Rigid3d(R, c - R * c);
  }
  const std::vector<Rigid3d> joints = face.JointTransforms(state);
  EdgeStats stats;
  for (const Camera& full : rig.cameras) {
    for (int s = 0; s < 2; ++s) {
      const ProjectedFrame whole = ProjectLandmarks(scene, truth, full);
      if (!whole.pupil_centre[s].allFinite()) continue;
      const Camera cam = Crop(full, whole.pupil_centre[s], 160, 120);
      const cv::Mat plate = synth::RenderPlate(face, truth.skin_in_head, joints, head_from_rig, cam, SharpPlates(), 1);
      const ProjectedFrame p = ProjectFrame(scene, drawn, cam);
      const ProjectedFrame p_truth = ProjectFrame(scene, truth, cam);
      const Polyline2d& iris = p.iris[s];
      const int n = int(iris.px.size());
      if (n < 8) continue;
      Eigen::Vector2d centre = Eigen::Vector2d::Zero();
      for (const auto& q : iris.px) centre += q / n;
      for (int k = 0; k < n; k += 3) {
        // Only where the rendered boundary has the eye on both sides (no lid, no plate border).
        if (!iris.visible[k] || !AllMesh(p_truth.depth, iris.px[k], 4, 1 + scene.eye[s])) continue;
        const Eigen::Vector2d t = iris.px[(k + 1) % n] - iris.px[(k + n - 1) % n];
        Eigen::Vector2d normal(t.y(), -t.x());
        normal.normalize();
        if (normal.dot(iris.px[k] - centre) < 0) normal = -normal;
        const double e = EdgeOffset(plate, iris.px[k], normal);
        if (std::isfinite(e)) stats.Add(e);
      }
    }
  }
  return stats;
}

TEST(ReviewOverlay, IrisContoursLieOnTheRenderedIrisWithinHalfAPixel) {
  const EdgeStats stats = MeasureIris(0.0);
  std::printf("iris: %d edge samples, mean %.3f px, max %.3f px\n", stats.samples, stats.mean(), stats.max_px);
  ASSERT_GE(stats.samples, 60);
  EXPECT_LT(stats.max_px, 0.5);
  EXPECT_LT(stats.mean(), 0.2);
}

TEST(ReviewOverlay, IrisMeasurementSeesAOneDegreeGazeError) {
  // The same measurement on a drawing with the eyes turned by 1 degree: it must fail the bound,
  // so the test above is not passing by construction.
  const EdgeStats stats = MeasureIris(1.0 * M_PI / 180.0);
  ASSERT_GE(stats.samples, 30);
  EXPECT_GT(stats.max_px, 0.8);
}

// Teeth silhouettes of both rows in every camera, for an open mouth with helmet slip; the
// drawn teeth are moved by `shift_mm` along head Y (0: the truth).
void MeasureTeeth(double shift_mm, EdgeStats stats[2]) {
  const synth::SynthFace& face = Face();
  const ReviewScene scene = ReviewScene::FromActor(face.actor());
  const Calibration rig = synth::MakeHmcRig(face, 4, 720, 1280);
  synth::FaceState state = face.NeutralState();
  state.jaw = Eigen::Vector3d(0.8, 0.1, 0.1);  // mouth open: the incisal edges face the dark gap
  const Rigid3d head_from_rig = Rigid3d::FromAxisAngle(Eigen::Vector3d(-0.003, 0.002, 0.001), Eigen::Vector3d(-0.2, 0.3, 0.1));
  const ReviewFrame truth = TruthFrame(face, scene, state, head_from_rig);
  ReviewFrame drawn = truth;
  for (int s = 0; s < 2; ++s) {
    drawn.part_from_rest[scene.teeth[s]] =
        Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, shift_mm, 0)) * truth.part_from_rest[scene.teeth[s]];
  }
  const std::vector<Rigid3d> joints = face.JointTransforms(state);
  for (const Camera& full : rig.cameras) {
    const ProjectedFrame whole = ProjectLandmarks(scene, truth, full);
    for (int s = 0; s < 2; ++s) {
      // One crop per row, centred on its incisor: with the mouth this open the two rows lie
      // further apart than a crop is tall (a crop between them shows neither incisal edge).
      if (!whole.incisor[s].allFinite()) continue;
      const Camera cam = Crop(full, whole.incisor[s], 240, 160);
      const cv::Mat plate = synth::RenderPlate(face, truth.skin_in_head, joints, head_from_rig, cam, SharpPlates(), 1);
      const ProjectedFrame p = ProjectFrame(scene, drawn, cam);
      // Where the rendering is clean is a property of the truth.
      const FragmentBuffer& depth = shift_mm == 0 ? p.depth : ProjectFrame(scene, truth, cam).depth;
      const int id = 1 + scene.teeth[s];
      for (const Polyline2d& line : p.teeth_silhouette[s]) {
        for (size_t k = 1; k + 1 < line.px.size(); ++k) {
          if (!line.visible[k]) continue;
          const Eigen::Vector2d t = line.px[k + 1] - line.px[k - 1];
          if (t.norm() < 1e-6) continue;
          Eigen::Vector2d normal = Eigen::Vector2d(t.y(), -t.x()).normalized();
          // Outward: the teeth on the inside, nothing (the dark mouth) on the outside.
          if (MeshAt(depth, line.px[k] + 2.5 * normal) == id) normal = -normal;
          bool clean = true;
          for (double s2 = 1.0; s2 <= 3.5 && clean; s2 += 0.5) {
            clean = MeshAt(depth, line.px[k] - s2 * normal) == id && MeshAt(depth, line.px[k] + s2 * normal) == -1;
            // Stay clear of the tooth gaps and the ends of the edge (corners).
            const Eigen::Vector2d side(-normal.y(), normal.x());
            clean = clean && MeshAt(depth, line.px[k] - s2 * normal + 2.0 * side) == id &&
                    MeshAt(depth, line.px[k] - s2 * normal - 2.0 * side) == id;
          }
          if (!clean) continue;
          const double e = EdgeOffset(plate, line.px[k], normal, 1.0);
          if (std::isfinite(e)) stats[s].Add(e);
        }
      }
    }
  }
}

TEST(ReviewOverlay, TeethSilhouettesLieOnTheRenderedTeethWithinHalfAPixel) {
  EdgeStats stats[2];
  MeasureTeeth(0.0, stats);
  for (int s = 0; s < 2; ++s) {
    std::printf("%s: %d edge samples, mean %.3f px, max %.3f px\n", s ? "lower teeth" : "upper teeth", stats[s].samples,
                stats[s].mean(), stats[s].max_px);
  }
  for (int s = 0; s < 2; ++s) {
    ASSERT_GE(stats[s].samples, 30) << (s ? "lower" : "upper") << " teeth";
    EXPECT_LT(stats[s].max_px, 0.5) << (s ? "lower" : "upper") << " teeth";
    EXPECT_LT(stats[s].mean(), 0.2) << (s ? "lower" : "upper") << " teeth";
  }
}

TEST(ReviewOverlay, DrawsEveryLayerInsideTheImage) {
  const synth::SynthFace& face = Face();
  const ReviewScene scene = ReviewScene::FromActor(face.actor());
  const Calibration rig = synth::MakeHmcRig(face, 2, 360, 640);
  synth::FaceState state = face.NeutralState();
  state.jaw = Eigen::Vector3d(0.7, 0, 0);
  const ReviewFrame truth = TruthFrame(face, scene, state, Rigid3d());
  const Camera& cam = rig.cameras[0];
  const ProjectedFrame p = ProjectFrame(scene, truth, cam);
  EXPECT_GT(p.skin_a.size(), 1000u);
  EXPECT_FALSE(p.teeth_silhouette[0].empty());
  EXPECT_EQ(p.iris[0].px.size(), 180u);
  int visible_markers = 0;
  for (uint8_t v : p.marker_visible) visible_markers += v;
  EXPECT_GT(visible_markers, 50);
  CameraObservations obs;
  obs.markers = p.markers;
  obs.markers.col(0) += Eigen::Vector2d(4, 0);
  const FrameErrors e = ComputeErrors(p, obs);
  EXPECT_NEAR(e.marker_max_px, 4.0, 1e-9);
  EXPECT_NEAR(e.marker_rms_px, 4.0 / std::sqrt(double(e.markers)), 1e-9);
  EXPECT_EQ(e.pupil_px[0], -1);
  // Each layer changes pixels; none leaves NaNs.
  for (unsigned layer : {kLayerMesh, kLayerTeeth, kLayerEyes, kLayerMarkers, kLayerHud}) {
    cv::Mat img(cam.height, cam.width, CV_32FC3, cv::Scalar(0.1, 0.1, 0.1));
    OverlayStyle style;
    style.layers = layer;
    DrawOverlay(p, obs, style, HeadsUpLine("shot", cam.name, 3, e), &img);
    EXPECT_GT(cv::norm(img - cv::Mat(img.size(), CV_32FC3, cv::Scalar(0.1, 0.1, 0.1))), 1.0) << LayersToString(layer);
    EXPECT_TRUE(cv::checkRange(img));
  }
}

TEST(ReviewOverlay, IncisorPointIsTheFrontCentreOfEachRow) {
  const Actor& actor = Face().actor();
  const Eigen::Vector3d upper = IncisorPoint(*actor.FindPart("teeth_upper"));
  const Eigen::Vector3d lower = IncisorPoint(*actor.FindPart("teeth_lower"));
  EXPECT_LT(std::abs(upper.x()), 2.0);
  EXPECT_LT(std::abs(lower.x()), 2.0);
  EXPECT_LT(upper.y(), actor.FindPart("teeth_upper")->mesh.vertices.col(1).mean());  // incisal edge, not root
  EXPECT_GT(lower.y(), actor.FindPart("teeth_lower")->mesh.vertices.col(1).mean());
  // The lower row's tip agrees with the synthetic face's own definition.
  EXPECT_LT((lower - Face().IncisorTip(Eigen::Vector3d::Zero())).norm(), 1e-9);
}

}  // namespace
}  // namespace sinew
