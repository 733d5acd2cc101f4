#pragma once
// Review overlays (DESIGN §5.11, paper §7.1): one frame's solved (or true) face projected into a
// camera and drawn over its plate.
//
// The same per-frame state feeds truth and solves: skin vertices and rigid-part transforms in
// head space, solved marker positions in head space and the frame's head_from_rig. Points go
// head -> rig with the inverse stabilisation and rig -> pixel through Camera::Project (the one
// projection of calibration/camera.h, distortion included).
//
// Pixel conventions: ProjectedFrame and CameraObservations hold CAMERA pixels (pixel centres at
// integers, as tracks2d/*.csv); the rasteriser and review/draw.h use centres at +0.5, and the
// conversion happens inside ProjectFrame / DrawOverlay.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "calibration/camera.h"
#include "core/mesh.h"
#include "core/rigid.h"
#include "model/actor.h"
#include "review/rasterizer.h"

namespace sinew {

// Geometry shared by every frame: skin topology, rigid parts, marker names.
struct ReviewScene {
  FaceMatrix skin_faces;
  std::vector<RigidPart> parts;  // rest pose, head space (actor order)
  std::vector<Eigen::Vector3d> joint_rest_positions = std::vector<Eigen::Vector3d>(kNumJoints, Eigen::Vector3d::Zero());
  std::vector<std::string> marker_names;  // rows of ReviewFrame::markers_in_head
  // Unique skin edges (vertex pairs), filled by Finish().
  std::vector<std::pair<int, int>> skin_edges;
  // Per part: unique edges and their one or two adjacent faces (-1 when the edge is a border).
  struct PartEdges {
    std::vector<std::pair<int, int>> edges;
    std::vector<std::pair<int, int>> faces;
  };
  std::vector<PartEdges> part_edges;
  // Index of the eye parts (left, right) and teeth parts (upper, lower) in `parts`, or -1.
  int eye[2] = {-1, -1};
  int teeth[2] = {-1, -1};

  // Builds the scene of an actor package (skin faces, parts, joints, marker names).
  static ReviewScene FromActor(const Actor& actor);
  // Computes the edge lists and part indices; call after filling the fields by hand.
  void Finish();
};

// One frame of a solve or of the ground truth. Everything in head space (mm).
struct ReviewFrame {
  int frame = 0;
  Eigen::MatrixX3d skin_in_head;              // #V x 3
  std::vector<Rigid3d> part_from_rest;        // one per scene part: x_posed = T * x_rest
  Eigen::MatrixX3d markers_in_head;           // #markers x 3 (rows with NaN: not solved); may be empty
  Rigid3d head_from_rig;
};

// Iris and pupil circles of an eye part in its rest frame: centre (head space) and radius (mm).
// The eye looks down +Z from its joint's rest position. The iris (limbus) lies at the plane
// eye.iris_depth_mm in front of the centre; the pupil is the circle where the eyeball sphere
// meets the cone of the pupil radius (depth sqrt(R² − r²)), where the plates paint it.
struct EyeCircle {
  Eigen::Vector3d centre_in_head;  // rest pose
  Eigen::Vector3d normal_in_head;  // +Z at rest
  double radius_mm = 0;
};
EyeCircle IrisCircle(const RigidPart& eye, const Eigen::Vector3d& eye_centre);
EyeCircle PupilCircle(const RigidPart& eye, const Eigen::Vector3d& eye_centre);

// A projected curve with per-point visibility (z-buffer). Camera pixels.
struct Polyline2d {
  std::vector<Eigen::Vector2d> px;
  std::vector<uint8_t> visible;
  bool closed = false;
};

struct ProjectOptions {
  // Samples along each iris / pupil circle.
  int circle_samples = 180;
  // Teeth silhouette edges are subdivided to about this length in pixels (distortion bends
  // straight edges).
  double edge_step_px = 3.0;
  // Depth tolerance of the visibility test, mm: skin-attached points (markers, eye contours).
  double visibility_tolerance_mm = 0.5;
  // Looser for silhouette edges, whose neighbouring pixels see steep depth.
  double silhouette_tolerance_mm = 2.0;
  // Compute skin edges (the `mesh` layer).
  bool skin_edges = true;
  // Skin vertices to project with their visibility (ProjectedFrame::skin_points): the review
  // page's wireframe (review/page.h).
  std::vector<int> skin_points;
};

// One frame seen by one camera.
struct ProjectedFrame {
  int width = 0, height = 0;
  // Skin + parts depth (mesh id 0 = skin, 1 + i = part i), rasteriser convention.
  FragmentBuffer depth;
  // Skin edges as segments a -> b with visibility of their midpoints.
  std::vector<Eigen::Vector2d> skin_a, skin_b;
  std::vector<uint8_t> skin_visible;
  // ProjectOptions::skin_points projected (NaN behind the camera) and their visibility.
  std::vector<Eigen::Vector2d> skin_points;
  std::vector<uint8_t> skin_point_visible;
  // Teeth silhouette edges (upper, lower) as subdivided 2-point... n-point polylines.
  std::vector<Polyline2d> teeth_silhouette[2];
  // Iris and pupil contours (left, right); empty when the eye looks away from the camera.
  Polyline2d iris[2], pupil[2];
  // Projections of the pupil centres and incisor points; NaN when behind the camera.
  Eigen::Vector2d pupil_centre[2], incisor[2];
  uint8_t pupil_visible[2] = {0, 0}, incisor_visible[2] = {0, 0};
  // Solved markers (2 x #markers; NaN where not solved or behind the camera).
  Eigen::Matrix2Xd markers;
  std::vector<uint8_t> marker_visible;
};

ProjectedFrame ProjectFrame(const ReviewScene& scene,
                            const ReviewFrame& frame,
                            const Camera& camera,
                            const ProjectOptions& options = ProjectOptions());

// Only the points needed for errors (markers, pupil centres, incisors), without rasterising:
// cheap enough for every frame of a shot. Visibility fields stay 0.
ProjectedFrame ProjectLandmarks(const ReviewScene& scene, const ReviewFrame& frame, const Camera& camera);

// What one camera observed in one frame (camera pixels, NaN = missing).
struct CameraObservations {
  Eigen::Matrix2Xd markers;                  // 2 x #markers, aligned with scene.marker_names
  Eigen::Vector2d pupils[2] = {Eigen::Vector2d::Constant(NAN), Eigen::Vector2d::Constant(NAN)};
  Eigen::Vector2d incisors[2] = {Eigen::Vector2d::Constant(NAN), Eigen::Vector2d::Constant(NAN)};
};

// Reprojection errors of one camera and frame (px); -1 where nothing was observed.
struct FrameErrors {
  double marker_rms_px = -1, marker_max_px = -1;
  int markers = 0;  // observed markers with a solved projection
  double pupil_px[2] = {-1, -1};    // left, right
  double teeth_px[2] = {-1, -1};    // upper, lower
};
FrameErrors ComputeErrors(const ProjectedFrame& projected, const CameraObservations& observed);

enum Layer : unsigned {
  kLayerMesh = 1,
  kLayerTeeth = 2,
  kLayerEyes = 4,
  kLayerMarkers = 8,
  kLayerHud = 16,
  kLayerAll = 31,
};
// "mesh,teeth,eyes,markers" (also "hud", "all"); throws InputError naming an unknown layer.
unsigned LayersFromString(const std::string& list);
std::string LayersToString(unsigned layers);

struct OverlayStyle {
  unsigned layers = kLayerAll;
  // Marker error colours: green below good_px, yellow to bad_px, red above.
  double marker_good_px = 1.0, marker_bad_px = 3.0;
  double line_width_px = 1.2;
  double font_scale = 0.5;
};

// Draws the layers on `image` (CV_32FC3 linear RGB, the camera's size). `hud` is the heads-up
// text (drawn when kLayerHud is set).
void DrawOverlay(const ProjectedFrame& projected,
                 const CameraObservations& observed,
                 const OverlayStyle& style,
                 const std::string& hud,
                 cv::Mat* image);

// "shot  camera  frame 12  markers 0.41 px (86)  teeth 0.3 / 0.5 px  pupils 0.2 / 0.3 px".
std::string HeadsUpLine(const std::string& shot,
                        const std::string& camera,
                        int frame,
                        const FrameErrors& errors);

}  // namespace sinew
