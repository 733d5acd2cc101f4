#include "review/overlay.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "review/draw.h"

namespace sinew {
namespace {

const Eigen::Vector2d kNaN2 = Eigen::Vector2d::Constant(NAN);

bool Finite(const Eigen::Vector2d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()); }

// Head-space point -> camera pixel (centres at integers) and camera depth; false when behind.
struct Projector {
  Projector(const Camera& camera, const Rigid3d& head_from_rig)
      : camera(camera), cam_from_head(camera.cam_from_rig * head_from_rig.Inverse()),
        camera_in_head(cam_from_head.Inverse().translation) {}
  bool operator()(const Eigen::Vector3d& p_in_head, Eigen::Vector2d* px, double* z) const {
    const Eigen::Vector3d pc = cam_from_head * p_in_head;
    *z = pc.z();
    return pc.z() > 1e-6 && camera.ProjectFromCamera(pc, px);
  }
  const Camera& camera;
  Rigid3d cam_from_head;
  Eigen::Vector3d camera_in_head;
};

bool Visible(const FragmentBuffer* depth, const Eigen::Vector2d& px, double z, double tolerance_mm) {
  return depth != nullptr && IsVisible(*depth, px.x() + 0.5, px.y() + 0.5, z, tolerance_mm);
}

Eigen::MatrixX3d ToScreen(const Eigen::MatrixX3d& points_in_head, const Projector& project,
                          std::vector<Eigen::Vector2d>* px_out) {
  Eigen::MatrixX3d screen(points_in_head.rows(), 3);
  if (px_out) px_out->assign(points_in_head.rows(), kNaN2);
  for (int v = 0; v < points_in_head.rows(); ++v) {
    Eigen::Vector2d px;
    double z;
    if (project(points_in_head.row(v).transpose(), &px, &z) && z > 1.0) {
      screen.row(v) << px.x() + 0.5, px.y() + 0.5, z;
      if (px_out) (*px_out)[v] = px;
    } else {
      screen.row(v) << 0, 0, -1;
    }
  }
  return screen;
}

Polyline2d ProjectCircle(const EyeCircle& rest, const Rigid3d& part_from_rest, const Projector& project,
                         const FragmentBuffer* depth, int samples, double tolerance_mm) {
  Polyline2d out;
  out.closed = true;
  // An orthonormal basis of the circle's plane at rest.
  Eigen::Vector3d u = rest.normal_in_head.unitOrthogonal();
  Eigen::Vector3d w = rest.normal_in_head.cross(u).normalized();
  for (int k = 0; k < samples; ++k) {
    const double a = 2.0 * M_PI * k / samples;
    const Eigen::Vector3d p = part_from_rest * (rest.centre_in_head + rest.radius_mm * (std::cos(a) * u + std::sin(a) * w));
    Eigen::Vector2d px;
    double z;
    if (!project(p, &px, &z)) {
      out.px.clear();
      out.visible.clear();
      return out;  // part of the circle behind the camera: draw nothing
    }
    out.px.push_back(px);
    out.visible.push_back(Visible(depth, px, z, tolerance_mm));
  }
  return out;
}

void Landmarks(const ReviewScene& scene, const ReviewFrame& frame, const Projector& project,
               const FragmentBuffer* depth, const ProjectOptions& options, ProjectedFrame* out) {
  for (int s = 0; s < 2; ++s) {
    out->pupil_centre[s] = out->incisor[s] = kNaN2;
    out->pupil_visible[s] = out->incisor_visible[s] = 0;
    Eigen::Vector2d px;
    double z;
    if (scene.eye[s] >= 0) {
      const RigidPart& eye = scene.parts[scene.eye[s]];
      const EyeCircle c = PupilCircle(eye, scene.joint_rest_positions[int(eye.joint)]);
      if (project(frame.part_from_rest[scene.eye[s]] * c.centre_in_head, &px, &z)) {
        out->pupil_centre[s] = px;
        out->pupil_visible[s] = Visible(depth, px, z, options.visibility_tolerance_mm);
      }
    }
    if (scene.teeth[s] >= 0) {
      const Eigen::Vector3d p = frame.part_from_rest[scene.teeth[s]] * IncisorPoint(scene.parts[scene.teeth[s]]);
      if (project(p, &px, &z)) {
        out->incisor[s] = px;
        out->incisor_visible[s] = Visible(depth, px, z, options.silhouette_tolerance_mm);
      }
    }
  }
  const int M = int(frame.markers_in_head.rows());
  out->markers.setConstant(2, M, NAN);
  out->marker_visible.assign(M, 0);
  for (int m = 0; m < M; ++m) {
    const Eigen::Vector3d p = frame.markers_in_head.row(m).transpose();
    if (!p.allFinite()) continue;
    Eigen::Vector2d px;
    double z;
    if (!project(p, &px, &z)) continue;
    out->markers.col(m) = px;
    out->marker_visible[m] = Visible(depth, px, z, options.visibility_tolerance_mm);
  }
}

void CheckFrame(const ReviewScene& scene, const ReviewFrame& frame) {
  SINEW_CHECK(frame.part_from_rest.size() == scene.parts.size())
      << "frame " << frame.frame << ": " << frame.part_from_rest.size() << " part transforms for "
      << scene.parts.size() << " parts";
  SINEW_CHECK(frame.markers_in_head.rows() == 0 || frame.markers_in_head.rows() == int(scene.marker_names.size()));
}

// Splits a polyline into runs of equal visibility and draws each run.
void DrawRuns(cv::Mat* image, const Polyline2d& line, const StrokeStyle& shown, const StrokeStyle& hidden) {
  const int n = int(line.px.size());
  if (n < 2) return;
  const int segments = line.closed ? n : n - 1;
  // Segment k (k -> k+1) is visible when both ends are.
  std::vector<Eigen::Vector2d> run;
  int run_state = -1;
  auto flush = [&]() {
    if (run.size() >= 2) DrawPolyline(image, run, false, run_state ? shown : hidden);
    run.clear();
  };
  for (int k = 0; k < segments; ++k) {
    const int a = k, b = (k + 1) % n;
    const int state = line.visible[a] && line.visible[b] ? 1 : 0;
    if (state != run_state) {
      flush();
      run_state = state;
    }
    if (run.empty()) run.push_back(line.px[a] + Eigen::Vector2d(0.5, 0.5));
    run.push_back(line.px[b] + Eigen::Vector2d(0.5, 0.5));
  }
  flush();
}

Eigen::Vector3f ErrorColour(double e, const OverlayStyle& s) {
  if (e < s.marker_good_px) return {0.15f, 1.0f, 0.2f};
  if (e < s.marker_bad_px) return {1.0f, 0.85f, 0.05f};
  return {1.0f, 0.1f, 0.08f};
}

std::string Fmt(double v, int digits = 2) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

}  // namespace

ReviewScene ReviewScene::FromActor(const Actor& actor) {
  ReviewScene s;
  s.skin_faces = actor.neutral.faces;
  s.parts = actor.parts;
  s.joint_rest_positions = actor.joint_rest_positions;
  s.marker_names = actor.markers.Names();
  s.Finish();
  return s;
}

void ReviewScene::Finish() {
  auto edges_of = [](const FaceMatrix& F, std::vector<std::pair<int, int>>* edges,
                     std::vector<std::pair<int, int>>* faces) {
    std::map<std::pair<int, int>, std::pair<int, int>> m;
    for (int f = 0; f < F.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const int a = F(f, k), b = F(f, (k + 1) % 3);
        auto it = m.emplace(std::make_pair(std::min(a, b), std::max(a, b)), std::make_pair(f, -1));
        if (!it.second) it.first->second.second = f;
      }
    }
    edges->clear();
    if (faces) faces->clear();
    for (const auto& e : m) {
      edges->push_back(e.first);
      if (faces) faces->push_back(e.second);
    }
  };
  edges_of(skin_faces, &skin_edges, nullptr);
  part_edges.assign(parts.size(), PartEdges());
  eye[0] = eye[1] = teeth[0] = teeth[1] = -1;
  for (size_t i = 0; i < parts.size(); ++i) {
    edges_of(parts[i].mesh.faces, &part_edges[i].edges, &part_edges[i].faces);
    const std::string& n = parts[i].name;
    if (n == "eye_left" && parts[i].is_eye) eye[0] = int(i);
    if (n == "eye_right" && parts[i].is_eye) eye[1] = int(i);
    if (n == "teeth_upper") teeth[0] = int(i);
    if (n == "teeth_lower") teeth[1] = int(i);
  }
}

EyeCircle IrisCircle(const RigidPart& eye, const Eigen::Vector3d& eye_centre) {
  EyeCircle c;
  c.normal_in_head = Eigen::Vector3d::UnitZ();
  c.centre_in_head = eye_centre + eye.eye.iris_depth_mm * c.normal_in_head;
  c.radius_mm = eye.eye.iris_radius_mm;
  return c;
}

EyeCircle PupilCircle(const RigidPart& eye, const Eigen::Vector3d& eye_centre) {
  EyeCircle c;
  const double R = eye.eye.eyeball_radius_mm, r = eye.eye.pupil_radius_mm;
  c.normal_in_head = Eigen::Vector3d::UnitZ();
  c.centre_in_head = eye_centre + std::sqrt(std::max(0.0, R * R - r * r)) * c.normal_in_head;
  c.radius_mm = r;
  return c;
}

ProjectedFrame ProjectLandmarks(const ReviewScene& scene, const ReviewFrame& frame, const Camera& camera) {
  CheckFrame(scene, frame);
  ProjectedFrame out;
  out.width = camera.width;
  out.height = camera.height;
  const Projector project(camera, frame.head_from_rig);
  Landmarks(scene, frame, project, nullptr, ProjectOptions(), &out);
  return out;
}

ProjectedFrame ProjectFrame(const ReviewScene& scene,
                            const ReviewFrame& frame,
                            const Camera& camera,
                            const ProjectOptions& options) {
  CheckFrame(scene, frame);
  ProjectedFrame out;
  out.width = camera.width;
  out.height = camera.height;
  const Projector project(camera, frame.head_from_rig);
  // Depth: the skin (an open shell: both windings) and the closed rigid parts (back faces culled).
  out.depth.Reset(camera.width, camera.height);
  std::vector<Eigen::Vector2d> skin_px;
  if (frame.skin_in_head.rows() > 0) {
    RasterizeMesh(ToScreen(frame.skin_in_head, project, &skin_px), scene.skin_faces, 0, CullMode::kBack, &out.depth);
  }
  std::vector<Eigen::MatrixX3d> posed(scene.parts.size());
  for (size_t i = 0; i < scene.parts.size(); ++i) {
    posed[i] = frame.part_from_rest[i].Apply(scene.parts[i].mesh.vertices);
    RasterizeMesh(ToScreen(posed[i], project, nullptr), scene.parts[i].mesh.faces, int(i) + 1, CullMode::kBack,
                  &out.depth);
  }
  // Skin edges, visible where their midpoint is.
  if (options.skin_edges && frame.skin_in_head.rows() > 0) {
    out.skin_a.reserve(scene.skin_edges.size());
    out.skin_b.reserve(scene.skin_edges.size());
    out.skin_visible.reserve(scene.skin_edges.size());
    for (const auto& e : scene.skin_edges) {
      const Eigen::Vector2d& a = skin_px[e.first];
      const Eigen::Vector2d& b = skin_px[e.second];
      if (!Finite(a) || !Finite(b)) continue;
      if (!camera.InImage(a, -50) && !camera.InImage(b, -50)) continue;
      const Eigen::Vector3d mid = 0.5 * (frame.skin_in_head.row(e.first) + frame.skin_in_head.row(e.second)).transpose();
      Eigen::Vector2d pm;
      double z;
      if (!project(mid, &pm, &z)) continue;
      out.skin_a.push_back(a);
      out.skin_b.push_back(b);
      out.skin_visible.push_back(Visible(&out.depth, pm, z, options.visibility_tolerance_mm));
    }
  }
  if (!options.skin_points.empty() && frame.skin_in_head.rows() > 0) {
    out.skin_points.assign(options.skin_points.size(), kNaN2);
    out.skin_point_visible.assign(options.skin_points.size(), 0);
    for (size_t k = 0; k < options.skin_points.size(); ++k) {
      const int v = options.skin_points[k];
      SINEW_CHECK(v >= 0 && v < frame.skin_in_head.rows()) << "skin point " << v << " out of range";
      Eigen::Vector2d px;
      double z;
      if (!project(frame.skin_in_head.row(v).transpose(), &px, &z)) continue;
      out.skin_points[k] = px;
      out.skin_point_visible[k] = Visible(&out.depth, px, z, options.visibility_tolerance_mm);
    }
  }
  // Teeth silhouettes: edges between a face turned to the camera and one turned away (or borders).
  for (int s = 0; s < 2; ++s) {
    const int t = scene.teeth[s];
    if (t < 0) continue;
    const FaceMatrix& F = scene.parts[t].mesh.faces;
    const Eigen::MatrixX3d& P = posed[t];
    // Facing as the rasteriser decides it (the sign of the projected triangle's area, lens
    // distortion included), so the silhouette is the outline of exactly the faces it draws.
    std::vector<Eigen::Vector2d> vpx(P.rows());
    std::vector<uint8_t> vok(P.rows());
    for (int v = 0; v < P.rows(); ++v) {
      double z;
      vok[v] = project(P.row(v).transpose(), &vpx[v], &z) && z > 1.0;
    }
    std::vector<int8_t> facing(F.rows());
    for (int f = 0; f < F.rows(); ++f) {
      const int i0 = F(f, 0), i1 = F(f, 1), i2 = F(f, 2);
      if (!vok[i0] || !vok[i1] || !vok[i2]) {
        facing[f] = 0;
        continue;
      }
      const Eigen::Vector2d d1 = vpx[i1] - vpx[i0], d2 = vpx[i2] - vpx[i0];
      facing[f] = d1.x() * d2.y() - d1.y() * d2.x() < 0 ? 1 : 0;
    }
    const ReviewScene::PartEdges& pe = scene.part_edges[t];
    for (size_t e = 0; e < pe.edges.size(); ++e) {
      const int f0 = pe.faces[e].first, f1 = pe.faces[e].second;
      if (f1 >= 0 && facing[f0] == facing[f1]) continue;
      if (f1 < 0 && !facing[f0]) continue;
      const Eigen::Vector3d a = P.row(pe.edges[e].first).transpose(), b = P.row(pe.edges[e].second).transpose();
      Eigen::Vector2d pa, pb;
      double za, zb;
      if (!project(a, &pa, &za) || !project(b, &pb, &zb)) continue;
      const int n = std::clamp(int(std::ceil((pa - pb).norm() / options.edge_step_px)), 1, 200);
      Polyline2d line;
      for (int k = 0; k <= n; ++k) {
        Eigen::Vector2d px;
        double z;
        if (!project(a + (b - a) * (double(k) / n), &px, &z)) break;
        line.px.push_back(px);
        line.visible.push_back(Visible(&out.depth, px, z, options.silhouette_tolerance_mm));
      }
      if (line.px.size() >= 2) out.teeth_silhouette[s].push_back(std::move(line));
    }
  }
  // Iris and pupil contours: the 3D circles carried by the eye's transform, projected.
  for (int s = 0; s < 2; ++s) {
    const int e = scene.eye[s];
    if (e < 0) continue;
    const RigidPart& eye = scene.parts[e];
    const Eigen::Vector3d c = scene.joint_rest_positions[int(eye.joint)];
    out.iris[s] = ProjectCircle(IrisCircle(eye, c), frame.part_from_rest[e], project, &out.depth,
                                options.circle_samples, options.visibility_tolerance_mm);
    out.pupil[s] = ProjectCircle(PupilCircle(eye, c), frame.part_from_rest[e], project, &out.depth,
                                 options.circle_samples, options.visibility_tolerance_mm);
  }
  Landmarks(scene, frame, project, &out.depth, options, &out);
  return out;
}

FrameErrors ComputeErrors(const ProjectedFrame& projected, const CameraObservations& observed) {
  FrameErrors e;
  const int M = std::min<int>(projected.markers.cols(), observed.markers.cols());
  double sum2 = 0, max_e = 0;
  for (int m = 0; m < M; ++m) {
    const Eigen::Vector2d o = observed.markers.col(m), p = projected.markers.col(m);
    if (!Finite(o) || !Finite(p)) continue;
    const double d = (o - p).norm();
    sum2 += d * d;
    max_e = std::max(max_e, d);
    ++e.markers;
  }
  if (e.markers > 0) {
    e.marker_rms_px = std::sqrt(sum2 / e.markers);
    e.marker_max_px = max_e;
  }
  for (int s = 0; s < 2; ++s) {
    if (Finite(observed.pupils[s]) && Finite(projected.pupil_centre[s]))
      e.pupil_px[s] = (observed.pupils[s] - projected.pupil_centre[s]).norm();
    if (Finite(observed.incisors[s]) && Finite(projected.incisor[s]))
      e.teeth_px[s] = (observed.incisors[s] - projected.incisor[s]).norm();
  }
  return e;
}

unsigned LayersFromString(const std::string& list) {
  unsigned layers = 0;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item == "mesh") layers |= kLayerMesh;
    else if (item == "teeth") layers |= kLayerTeeth;
    else if (item == "eyes") layers |= kLayerEyes;
    else if (item == "markers") layers |= kLayerMarkers;
    else if (item == "hud") layers |= kLayerHud;
    else if (item == "all") layers |= kLayerAll;
    else if (item == "none" || item.empty()) {
    } else {
      SINEW_THROW_INPUT() << "--layers: unknown layer '" << item << "' (expected mesh, teeth, eyes, markers, hud, all)";
    }
  }
  return layers;
}

std::string LayersToString(unsigned layers) {
  std::string s;
  const char* names[] = {"mesh", "teeth", "eyes", "markers", "hud"};
  for (int i = 0; i < 5; ++i) {
    if (layers & (1u << i)) s += std::string(s.empty() ? "" : ",") + names[i];
  }
  return s.empty() ? "none" : s;
}

void DrawOverlay(const ProjectedFrame& projected,
                 const CameraObservations& observed,
                 const OverlayStyle& style,
                 const std::string& hud,
                 cv::Mat* image) {
  SINEW_CHECK(image->type() == CV_32FC3 && image->cols == projected.width && image->rows == projected.height);
  const Eigen::Vector2d half(0.5, 0.5);
  const double w = style.line_width_px;
  if (style.layers & kLayerMesh) {
    // Thousands of hairline edges: rasterised with OpenCV's anti-aliased 8-bit lines into two
    // coverage masks (visible, hidden and dashed), then composited once each. Strokes under 1 px
    // wide draw 1 px at reduced opacity, as review/draw.h does.
    const double width = 0.8 * w;
    const double scale = std::min(1.0, width);
    thread_local cv::Mat1b shown_mask, hidden_mask;
    shown_mask.create(image->rows, image->cols);
    hidden_mask.create(image->rows, image->cols);
    shown_mask.setTo(0);
    hidden_mask.setTo(0);
    const int thickness = std::max(1, int(std::lround(width)));
    constexpr int kShift = 4;  // 1/16 px sub-pixel positions
    auto fixed = [](const Eigen::Vector2d& p) {
      return cv::Point(int(std::lround(p.x() * (1 << kShift))), int(std::lround(p.y() * (1 << kShift))));
    };
    const double dash_on = 2.0, dash_off = 3.0;
    const Eigen::AlignedBox2d bounds(Eigen::Vector2d(-8, -8), Eigen::Vector2d(image->cols + 8, image->rows + 8));
    for (size_t i = 0; i < projected.skin_a.size(); ++i) {
      // Camera pixels: centres at integers, as cv::line expects.
      const Eigen::Vector2d& a = projected.skin_a[i];
      const Eigen::Vector2d& b = projected.skin_b[i];
      if (!bounds.contains(a) && !bounds.contains(b)) continue;
      const double length = (b - a).norm();
      if (length > 4 * (image->cols + image->rows)) continue;  // grazing the camera plane
      if (projected.skin_visible[i]) {
        cv::line(shown_mask, fixed(a), fixed(b), cv::Scalar(255), thickness, cv::LINE_AA, kShift);
      } else {
        const Eigen::Vector2d d = length > 0 ? Eigen::Vector2d((b - a) / length) : Eigen::Vector2d::Zero();
        for (double t = 0; t < length; t += dash_on + dash_off) {
          cv::line(hidden_mask, fixed(a + t * d), fixed(a + std::min(length, t + dash_on) * d), cv::Scalar(255), thickness,
                   cv::LINE_AA, kShift);
        }
      }
    }
    const Eigen::Vector3f colour(0.25f, 0.9f, 0.55f);
    auto composite = [&](const cv::Mat1b& mask, double opacity) {
      const float k = float(opacity * scale / 255.0);
      for (int y = 0; y < image->rows; ++y) {
        const uint8_t* m = mask.ptr<uint8_t>(y);
        cv::Vec3f* row = image->ptr<cv::Vec3f>(y);
        for (int x = 0; x < image->cols; ++x) {
          if (m[x] == 0) continue;
          const float alpha = m[x] * k;
          for (int c = 0; c < 3; ++c) row[x][c] += (colour[c] - row[x][c]) * alpha;
        }
      }
    };
    composite(hidden_mask, 0.15);
    composite(shown_mask, 0.35);
  }
  if (style.layers & kLayerTeeth) {
    for (int s = 0; s < 2; ++s) {
      StrokeStyle shown, hidden;
      shown.color = s == 0 ? Eigen::Vector3f(1.0f, 0.85f, 0.2f) : Eigen::Vector3f(1.0f, 0.45f, 0.1f);
      shown.width_px = 1.3 * w;
      hidden = shown;
      hidden.opacity = 0.3;
      hidden.width_px = w;
      hidden.dash_px = {3.0, 3.0};
      for (const Polyline2d& line : projected.teeth_silhouette[s]) DrawRuns(image, line, shown, hidden);
    }
  }
  if (style.layers & kLayerEyes) {
    for (int s = 0; s < 2; ++s) {
      StrokeStyle iris, pupil, hidden;
      iris.color = {0.2f, 0.85f, 1.0f};
      iris.width_px = w;
      pupil.color = {1.0f, 0.3f, 0.95f};
      pupil.width_px = w;
      hidden = iris;
      hidden.opacity = 0.3;
      hidden.dash_px = {2.0, 3.0};
      DrawRuns(image, projected.iris[s], iris, hidden);
      hidden.color = pupil.color;
      DrawRuns(image, projected.pupil[s], pupil, hidden);
      for (const Eigen::Vector2d& o : {observed.pupils[s]}) {
        if (!Finite(o)) continue;
        StrokeStyle cross;
        cross.color = {1.0f, 1.0f, 1.0f};
        cross.width_px = 1.0;
        DrawLine(image, o + half + Eigen::Vector2d(-3, 0), o + half + Eigen::Vector2d(3, 0), cross);
        DrawLine(image, o + half + Eigen::Vector2d(0, -3), o + half + Eigen::Vector2d(0, 3), cross);
        if (Finite(projected.pupil_centre[s])) {
          cross.color = ErrorColour((o - projected.pupil_centre[s]).norm(), style);
          DrawLine(image, o + half, projected.pupil_centre[s] + half, cross);
        }
      }
    }
    (void)0;
  }
  if (style.layers & kLayerTeeth) {
    for (int s = 0; s < 2; ++s) {
      const Eigen::Vector2d& o = observed.incisors[s];
      if (!Finite(o)) continue;
      StrokeStyle cross;
      cross.color = {1.0f, 1.0f, 1.0f};
      DrawLine(image, o + half + Eigen::Vector2d(-3, -3), o + half + Eigen::Vector2d(3, 3), cross);
      DrawLine(image, o + half + Eigen::Vector2d(-3, 3), o + half + Eigen::Vector2d(3, -3), cross);
      if (Finite(projected.incisor[s])) {
        cross.color = ErrorColour((o - projected.incisor[s]).norm(), style);
        DrawLine(image, o + half, projected.incisor[s] + half, cross);
      }
    }
  }
  if (style.layers & kLayerMarkers) {
    const int M = int(projected.markers.cols());
    StrokeStyle ring;
    ring.color = {0.95f, 0.95f, 0.95f};
    ring.width_px = 1.0;
    ring.opacity = 0.8;
    for (int m = 0; m < M; ++m) {
      const Eigen::Vector2d p = projected.markers.col(m);
      const bool has_obs = m < observed.markers.cols() && Finite(Eigen::Vector2d(observed.markers.col(m)));
      const Eigen::Vector2d o = has_obs ? Eigen::Vector2d(observed.markers.col(m)) : kNaN2;
      if (has_obs) DrawCircle(image, o + half, 3.0, ring);
      if (!Finite(p)) continue;
      if (!has_obs && !projected.marker_visible[m]) continue;  // neither seen nor visible
      Eigen::Vector3f colour(0.3f, 0.55f, 1.0f);  // solved, not observed
      if (has_obs) {
        const double e = (o - p).norm();
        colour = ErrorColour(e, style);
        StrokeStyle line;
        line.color = colour;
        line.width_px = 1.2;
        DrawLine(image, o + half, p + half, line);
      }
      FillDisc(image, p + half, 1.8, colour, projected.marker_visible[m] ? 1.0 : 0.5);
    }
  }
  if ((style.layers & kLayerHud) && !hud.empty()) {
    const int band = std::min(image->rows, int(std::ceil(28 * style.font_scale / 0.5)));
    (*image)(cv::Rect(0, 0, image->cols, band)) *= 0.3;
    TextStyle text;
    text.font_scale = style.font_scale;
    text.color = {1.0f, 1.0f, 1.0f};
    DrawText(image, hud, Eigen::Vector2d(6, band - 9 * style.font_scale / 0.5), text);
  }
}

std::string HeadsUpLine(const std::string& shot, const std::string& camera, int frame, const FrameErrors& e) {
  std::string s = shot + "  " + camera + "  frame " + std::to_string(frame);
  if (e.markers > 0) s += "  markers " + Fmt(e.marker_rms_px) + " px rms (" + std::to_string(e.markers) + ")";
  auto pair = [&](const char* what, const double* v) {
    if (v[0] < 0 && v[1] < 0) return;
    s += std::string("  ") + what + " " + (v[0] >= 0 ? Fmt(v[0], 1) : std::string("-")) + " / " +
         (v[1] >= 0 ? Fmt(v[1], 1) : std::string("-")) + " px";
  };
  pair("teeth", e.teeth_px);
  pair("pupils", e.pupil_px);
  return s;
}

}  // namespace sinew
