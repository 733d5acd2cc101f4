#include "synth/plates.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/random.h"
#include "review/rasterizer.h"

namespace sinew::synth {
namespace {

// Projects head-space points (after `rig_from_head`) into super-sampled screen coordinates.
Eigen::MatrixX3d ToScreen(const Eigen::MatrixX3d& points_in_head, const Rigid3d& cam_from_head,
                          const Camera& camera, int ss) {
  Eigen::MatrixX3d screen(points_in_head.rows(), 3);
  for (int v = 0; v < points_in_head.rows(); ++v) {
    const Eigen::Vector3d pc = cam_from_head * Eigen::Vector3d(points_in_head.row(v).transpose());
    Eigen::Vector2d px;
    if (pc.z() > 1.0 && camera.ProjectFromCamera(pc, &px)) {
      // Pixel centres are at integers in the camera model and at +0.5 in the rasteriser.
      screen.row(v) << (px.x() + 0.5) * ss, (px.y() + 0.5) * ss, pc.z();
    } else {
      screen.row(v) << 0, 0, -1;  // behind: the rasteriser skips its triangles
    }
  }
  return screen;
}

double Lambert(const Eigen::Vector3d& n, const Eigen::Vector3d& to_camera) {
  return std::max(0.0, n.normalized().dot(to_camera.normalized()));
}

}  // namespace

cv::Mat RenderPlate(const SynthFace& face,
                    const Eigen::MatrixX3d& skin,
                    const std::vector<Rigid3d>& joints,
                    const Rigid3d& head_from_rig,
                    const Camera& camera,
                    const PlateOptions& options,
                    uint64_t noise_seed,
                    std::vector<double>* dot_area_px) {
  const int ss = std::max(1, options.supersample);
  const int W = camera.width * ss, H = camera.height * ss;
  const Actor& actor = face.actor();
  const Rigid3d cam_from_head = camera.cam_from_rig * head_from_rig.Inverse();
  const Eigen::Vector3d camera_in_head = cam_from_head.Inverse().translation;

  // Meshes: 0 skin, then the rigid parts in actor order.
  std::vector<Eigen::MatrixX3d> posed;
  std::vector<const FaceMatrix*> faces;
  posed.push_back(skin);
  faces.push_back(&actor.neutral.faces);
  for (const RigidPart& p : actor.parts) {
    posed.push_back(joints[int(p.joint)].Apply(p.mesh.vertices));
    faces.push_back(&p.mesh.faces);
  }
  // One buffer per thread, reused: a 4x super-sampled portrait plate is ~3.7 M fragments.
  thread_local FragmentBuffer buffer;
  buffer.Reset(W, H);
  for (size_t m = 0; m < posed.size(); ++m) {
    RasterizeMesh(ToScreen(posed[m], cam_from_head, camera, ss), *faces[m], int(m), CullMode::kBack, &buffer);
  }
  const Eigen::MatrixX3d skin_normals = VertexNormals(skin, actor.neutral.faces);

  // Shade every sample.
  thread_local cv::Mat hi;
  hi.create(H, W, CV_32F);
  hi.setTo(cv::Scalar(options.background));
  std::vector<Eigen::Vector3d> eye_centers(2);
  for (int y = 0; y < H; ++y) {
    float* row = hi.ptr<float>(y);
    for (int x = 0; x < W; ++x) {
      const int i = buffer.Index(x, y);
      const int mesh = buffer.mesh_id[i];
      if (mesh < 0) continue;
      const int f = buffer.face_id[i];
      const Eigen::Vector3f b = buffer.barycentric[i];
      const FaceMatrix& F = *faces[mesh];
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) p += double(b[k]) * posed[mesh].row(F(f, k)).transpose();
      const Eigen::Vector3d to_camera = camera_in_head - p;
      double value;
      if (mesh == 0) {
        Eigen::Vector3d n = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) n += double(b[k]) * skin_normals.row(F(f, k)).transpose();
        value = options.skin_albedo * (0.22 + 0.78 * Lambert(n, to_camera));
      } else {
        const RigidPart& part = actor.parts[mesh - 1];
        Eigen::Vector3d rest = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) rest += double(b[k]) * part.mesh.vertices.row(F(f, k)).transpose();
        const Eigen::Vector3d n = (posed[mesh].row(F(f, 1)) - posed[mesh].row(F(f, 0)))
                                      .cross(posed[mesh].row(F(f, 2)) - posed[mesh].row(F(f, 0)))
                                      .transpose();
        const double shade = 0.3 + 0.7 * Lambert(n, to_camera);
        if (part.is_eye) {
          const Eigen::Vector3d c = actor.joint_rest_positions[int(part.joint)];
          const Eigen::Vector3d d = (rest - c).normalized();
          const double r_perp = std::hypot(d.x(), d.y()) * part.eye.eyeball_radius_mm;
          double albedo = 0.82;  // sclera
          if (d.z() > 0 && r_perp < part.eye.iris_radius_mm) {
            const double a = std::atan2(d.y(), d.x());
            albedo = 0.13 + 0.04 * std::sin(18.0 * a) * (r_perp / part.eye.iris_radius_mm);
            if (r_perp < part.eye.pupil_radius_mm) albedo = 0.015;
          }
          value = albedo * (0.35 + 0.65 * Lambert(n, to_camera));
        } else {
          // Teeth: white with darker gaps between the teeth.
          const double tooth = 7.0;
          const double phase = std::abs(std::fmod(rest.x() + 100.0 * tooth + 0.5 * tooth, tooth) - 0.5 * tooth);
          const double gap = phase > 0.5 * tooth - 0.45 ? 0.55 : 1.0;
          value = 0.88 * gap * shade;
        }
      }
      row[x] = float(value);
    }
  }
  // Painted dots: splat each marker over the samples of the skin within the dot radius.
  const MarkerLayout& layout = actor.markers;
  if (dot_area_px) dot_area_px->assign(layout.size(), 0.0);
  for (int m = 0; m < layout.size(); ++m) {
    SurfacePoint sp = layout.markers[m].surface;
    sp.depth_mm = 0.0;  // the dot lies on the skin; the offset is the paint's thickness
    const Eigen::Vector3d c = EvaluateSurfacePoint(sp, skin, actor.neutral.faces, skin_normals);
    const Eigen::Vector3d pc = cam_from_head * c;
    Eigen::Vector2d px;
    if (pc.z() <= 1.0 || !camera.ProjectFromCamera(pc, &px)) continue;
    const double radius_px = options.dot_radius_mm * camera.fx / pc.z() * 2.0 * ss + 2.0 * ss;
    const int x0 = std::max(0, int((px.x() + 0.5) * ss - radius_px)), x1 = std::min(W - 1, int((px.x() + 0.5) * ss + radius_px));
    const int y0 = std::max(0, int((px.y() + 0.5) * ss - radius_px)), y1 = std::min(H - 1, int((px.y() + 0.5) * ss + radius_px));
    const double r2 = options.dot_radius_mm * options.dot_radius_mm;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const int i = buffer.Index(x, y);
        if (buffer.mesh_id[i] != 0) continue;
        const int f = buffer.face_id[i];
        const Eigen::Vector3f b = buffer.barycentric[i];
        Eigen::Vector3d p = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) p += double(b[k]) * skin.row(actor.neutral.faces(f, k)).transpose();
        if ((p - c).squaredNorm() < r2) {
          hi.at<float>(y, x) = 0.035f;
          if (dot_area_px) (*dot_area_px)[m] += 1.0 / (ss * ss);
        }
      }
    }
  }
  // Box-filter down to the plate and add sensor noise.
  cv::Mat plate;
  cv::resize(hi, plate, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
  if (options.noise_sigma > 0) {
    Random rng(noise_seed);
    for (int y = 0; y < plate.rows; ++y) {
      float* row = plate.ptr<float>(y);
      for (int x = 0; x < plate.cols; ++x) {
        row[x] = float(std::clamp(row[x] + options.noise_sigma * rng.Normal(), 0.0, 1.0));
      }
    }
  }
  return plate;
}

}  // namespace sinew::synth

namespace sinew::synth {

Camera MakePreviewCamera(int width, int height, double yaw_rad) {
  Camera c;
  c.name = "preview";
  c.model = CameraModel::kPinhole;
  c.width = width;
  c.height = height;
  c.fx = c.fy = 2.6 * height;
  c.cx = (width - 1) / 2.0;
  c.cy = (height - 1) / 2.0;
  // Looks down -Z from 600 mm in front of the face, turned by yaw about the head's Y axis.
  const Eigen::Vector3d target(0, -5, 60);
  const Eigen::Vector3d pos = target + 600.0 * Eigen::Vector3d(std::sin(yaw_rad), 0.05, std::cos(yaw_rad));
  const Eigen::Vector3d z = (target - pos).normalized();
  Eigen::Vector3d y = Eigen::Vector3d(0, -1, 0) - z * z.dot(Eigen::Vector3d(0, -1, 0));
  y.normalize();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = z.transpose();
  c.cam_from_rig = Rigid3d(R, -R * pos);
  return c;
}

std::vector<std::string> PreviewExpressionNames() {
  return {"neutral", "smile", "surprise", "jaw_open", "pucker", "anger", "blink_look_left"};
}

FaceState PreviewExpression(const SynthFace& face, const std::string& name) {
  FaceState s = face.NeutralState();
  auto set = [&](const std::string& base, double v) {
    for (const char* suffix : {"_L", "_R", ""}) {
      const int k = face.ActuatorIndex(base + suffix);
      if (k >= 0) s.activation[k] = v;
    }
  };
  if (name == "smile") {
    set("zygomaticus_major", 1.0);
    set("orbicularis_oculi_orbital", 0.5);
    set("zygomaticus_minor", 0.4);
  } else if (name == "surprise") {
    set("frontalis_medial", 1.0);
    set("frontalis_lateral", 1.0);
    set("levator_palpebrae", 1.0);
    s.jaw[0] = 0.5;
  } else if (name == "jaw_open") {
    s.jaw = Eigen::Vector3d(1.0, 0.0, 0.0);
  } else if (name == "pucker") {
    set("orbicularis_oris_upper", 1.0);
    set("orbicularis_oris_lower", 1.0);
  } else if (name == "anger") {
    set("corrugator_supercilii", 1.0);
    set("procerus", 0.8);
    set("depressor_supercilii", 0.7);
    set("levator_labii_alaeque_nasi", 0.5);
    set("depressor_anguli_oris", 0.5);
  } else if (name == "blink_look_left") {
    set("orbicularis_oculi_palpebral", 0.8);
    s.eye_left = s.eye_right = Eigen::Vector2d(0.35, -0.1);
  } else if (name != "neutral") {
    SINEW_THROW_INPUT() << "expression: unknown name '" << name << "'";
  }
  return s;
}

}  // namespace sinew::synth
