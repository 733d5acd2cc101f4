#include "synth/synth_face.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "core/error.h"
#include "core/random.h"

namespace sinew::synth {
namespace {

constexpr double kDeg = M_PI / 180.0;

double Smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Saturating muscle response: s(1) = 1, concave (DESIGN §6 "saturating response").
double Saturate(double a) {
  static const double kNorm = std::tanh(1.6);
  return std::tanh(1.6 * std::clamp(a, 0.0, 1.0)) / kNorm;
}

// Jaw rig constants (head space, mm).
const Eigen::Vector3d kJawPivot(0.0, 2.0, 12.0);
constexpr double kMaxOpenDeg = 28.0;
constexpr double kCondyleOnsetDeg = 11.0;
constexpr double kCondyleSlideMm = 9.0;

}  // namespace

void SynthFaceOptions::Check() const {
  if (vertices < 500 || vertices > 400000) {
    SINEW_THROW_INPUT() << "--vertices: expected 500..400000, got " << vertices;
  }
  if (muscles < 8 || muscles > 400) SINEW_THROW_INPUT() << "--muscles: expected 8..400, got " << muscles;
  if (markers < 12 || markers > 2000) SINEW_THROW_INPUT() << "--markers: expected 12..2000, got " << markers;
  if (triangulation < 0 || triangulation > 2) {
    SINEW_THROW_INPUT() << "triangulation: expected 0, 1 or 2, got " << triangulation;
  }
  morph.Check();
}

SynthFace::SynthFace(const SynthFaceOptions& options) : options_(options), surface_(options.shape) {
  options_.Check();
  morph_ = options_.morph;
  for (int side = 0; side < 2; ++side) morph_.eye_centre[side] = surface_.EyeballCenter(side);
  {
    double u, v;
    SINEW_CHECK(surface_.Invert(0.0, surface_.shape().mouth_height_mm, &u, &v));
    morph_.mouth_centre = surface_.Point(u, v);
  }
  jaw_pivot_ = morph_.Apply(kJawPivot);
  BuildMesh();
  BuildParts();
  BuildActuators();
  BuildMuscles();
  BuildMarkers();
  BuildLandmarks();
}

int SynthFace::ActuatorIndex(const std::string& name) const {
  for (int i = 0; i < num_actuators(); ++i) {
    if (actuators_[i].name == name) return i;
  }
  return -1;
}

FaceState SynthFace::NeutralState() const {
  FaceState s;
  s.activation = Eigen::VectorXd::Zero(num_actuators());
  return s;
}

// ---------------------------------------------------------------------------------------------
// Geometry.

void SynthFace::BuildMesh() {
  const FaceShape& shape = surface_.shape();
  // Grid proportions from the arc lengths of the base.
  const double width_arc = 2.0 * shape.max_azimuth * shape.half_width_mm * 0.85;
  const double height_arc = (shape.max_elevation - shape.min_elevation) * shape.half_height_mm * 0.9;
  nu_ = std::max(12, int(std::lround(std::sqrt(options_.vertices * width_arc / height_arc))));
  nv_ = std::max(12, int(std::lround(double(options_.vertices) / nu_)));
  // A grid row lies exactly on the mouth line (y depends on v only).
  double u_m, v_m;
  SINEW_CHECK(surface_.Invert(0.0, shape.mouth_height_mm, &u_m, &v_m));
  const double dv = 2.0 / (nv_ - 1);
  mouth_row_ = int(std::lround((v_m + 1.0) / dv));
  const double offset = v_m - (-1.0 + mouth_row_ * dv);
  grid_u_.resize(nu_);
  grid_v_.resize(nv_);
  for (int i = 0; i < nu_; ++i) grid_u_[i] = -1.0 + 2.0 * i / (nu_ - 1);
  for (int j = 0; j < nv_; ++j) grid_v_[j] = std::clamp(-1.0 + j * dv + offset, -1.0, 1.0);

  // Vertices, with the slit row duplicated for the lower lip.
  std::vector<Eigen::Vector2d> uv;
  std::vector<bool> lower;
  grid_vertex_.assign(nu_ * nv_, -1);
  grid_lower_vertex_.assign(nu_ * nv_, -1);
  for (int j = 0; j < nv_; ++j) {
    for (int i = 0; i < nu_; ++i) {
      grid_vertex_[j * nu_ + i] = int(uv.size());
      uv.emplace_back(grid_u_[i], grid_v_[j]);
      lower.push_back(false);
    }
  }
  std::vector<int> slit_cols;
  for (int i = 1; i + 1 < nu_; ++i) {
    Eigen::Vector3d p;
    surface_.Base(grid_u_[i], grid_v_[mouth_row_], &p, nullptr);
    Eigen::Vector3d pl, pr;
    surface_.Base(grid_u_[i - 1], grid_v_[mouth_row_], &pl, nullptr);
    surface_.Base(grid_u_[i + 1], grid_v_[mouth_row_], &pr, nullptr);
    // Strictly inside: both neighbours also inside the slit, so the ends stay joined.
    if (std::abs(pl.x()) < shape.mouth_half_width_mm && std::abs(pr.x()) < shape.mouth_half_width_mm) {
      slit_cols.push_back(i);
    }
  }
  for (int i : slit_cols) {
    grid_lower_vertex_[mouth_row_ * nu_ + i] = int(uv.size());
    uv.emplace_back(grid_u_[i], grid_v_[mouth_row_]);
    lower.push_back(true);
  }
  // Triangles; the cells below the mouth row use the lower-lip copies.
  Random rng(options_.seed * 7919 + 17);
  std::vector<Eigen::Vector3i> faces;
  cell_faces_.assign((nu_ - 1) * (nv_ - 1) * 2, -1);
  auto vid = [&](int i, int j, bool below_mouth) {
    if (below_mouth && j == mouth_row_ && grid_lower_vertex_[j * nu_ + i] >= 0) {
      return grid_lower_vertex_[j * nu_ + i];
    }
    return grid_vertex_[j * nu_ + i];
  };
  for (int j = 0; j + 1 < nv_; ++j) {
    const bool below = (j + 1 == mouth_row_);  // cell between rows j and j+1 = mouth row
    for (int i = 0; i + 1 < nu_; ++i) {
      const int v00 = vid(i, j, below), v10 = vid(i + 1, j, below);
      const int v01 = vid(i, j + 1, below), v11 = vid(i + 1, j + 1, below);
      bool diag = (i + j) % 2 == 0;
      if (options_.triangulation == 1) diag = true;
      if (options_.triangulation == 2) diag = rng.Bernoulli(0.5);
      Eigen::Vector3i t[2];
      if (diag) {
        t[0] = {v00, v10, v11};
        t[1] = {v00, v11, v01};
      } else {
        t[0] = {v00, v10, v01};
        t[1] = {v10, v11, v01};
      }
      for (int k = 0; k < 2; ++k) {
        // Eye openings: drop triangles whose centroid falls inside the almond.
        Eigen::Vector2d c = Eigen::Vector2d::Zero();
        for (int m = 0; m < 3; ++m) {
          Eigen::Vector3d p;
          surface_.Base(uv[t[k][m]].x(), uv[t[k][m]].y(), &p, nullptr);
          c += p.head<2>() / 3.0;
        }
        if (surface_.EyeOpeningRadius(c.x(), c.y()) < 1.0) continue;
        cell_faces_[(j * (nu_ - 1) + i) * 2 + k] = int(faces.size());
        faces.push_back(t[k]);
      }
    }
  }
  // Compact: drop vertices no triangle uses.
  std::vector<int> remap(uv.size(), -1);
  for (const auto& f : faces) {
    for (int k = 0; k < 3; ++k) remap[f[k]] = 0;
  }
  int n = 0;
  for (int& r : remap) {
    if (r == 0) r = n++;
  }
  for (int& g : grid_vertex_) g = g >= 0 ? remap[g] : -1;
  for (int& g : grid_lower_vertex_) g = g >= 0 ? remap[g] : -1;
  uv_.resize(n);
  lower_lip_.resize(n);
  for (size_t v = 0; v < uv.size(); ++v) {
    if (remap[v] >= 0) {
      uv_[remap[v]] = uv[v];
      lower_lip_[remap[v]] = lower[v];
    }
  }
  TriMesh& mesh = actor_.neutral;
  mesh.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) mesh.faces(f, k) = remap[faces[f][k]];
  }

  // Rest positions and the local surface frame for sliding (DESIGN §6).
  rest_.resize(n, 3);
  normal_.resize(n, 3);
  tangent_u_.resize(n, 3);
  tangent_v_.resize(n, 3);
  suu_.resize(n, 3);
  suv_.resize(n, 3);
  svv_.resize(n, 3);
  tangent_pinv_.resize(n);
  const double h = 1e-3;
  for (int v = 0; v < n; ++v) {
    const double u0 = uv_[v].x(), v0 = uv_[v].y();
    const Eigen::Vector3d p = Point(u0, v0);
    const Eigen::Vector3d pu1 = Point(u0 + h, v0), pu0 = Point(u0 - h, v0);
    const Eigen::Vector3d pv1 = Point(u0, v0 + h), pv0 = Point(u0, v0 - h);
    const Eigen::Vector3d puv = Point(u0 + h, v0 + h), pmm = Point(u0 - h, v0 - h);
    const Eigen::Vector3d pum = Point(u0 + h, v0 - h), pmu = Point(u0 - h, v0 + h);
    rest_.row(v) = p;
    const Eigen::Vector3d tu = (pu1 - pu0) / (2 * h), tv = (pv1 - pv0) / (2 * h);
    tangent_u_.row(v) = tu;
    tangent_v_.row(v) = tv;
    suu_.row(v) = (pu1 - 2 * p + pu0) / (h * h);
    svv_.row(v) = (pv1 - 2 * p + pv0) / (h * h);
    suv_.row(v) = (puv - pum - pmu + pmm) / (4 * h * h);
    Eigen::Matrix<double, 3, 2> T;
    T << tu, tv;
    tangent_pinv_[v] = (T.transpose() * T).inverse() * T.transpose();
    normal_.row(v) = tu.cross(tv).normalized();
  }
  // Lips closed but not touching at rest: the two slit rows part by a fraction of a mm.
  for (int i = 0; i < nu_; ++i) {
    const int up = grid_vertex_[mouth_row_ * nu_ + i], lo = grid_lower_vertex_[mouth_row_ * nu_ + i];
    if (lo < 0 || up < 0) continue;
    const double x = rest_(up, 0) / shape.mouth_half_width_mm;
    const double gap = 0.25 * std::max(0.0, 1.0 - x * x);
    rest_(up, 1) += gap;
    rest_(lo, 1) -= gap;
  }
  mesh.vertices = rest_;
  rest_area_ = VertexAreas(rest_, mesh.faces);

  // Face mask: the front of the face.
  for (int v = 0; v < n; ++v) {
    Eigen::Vector3d b;
    surface_.Base(uv_[v].x(), uv_[v].y(), &b, nullptr);
    const double r = std::pow(b.x() / 66.0, 2) + std::pow((b.y() + 2.0) / 96.0, 2);
    if (r < 1.0) actor_.face_mask.push_back(v);
  }

  // Jaw skinning weight (ground truth, screw-interpolated) and lid weights.
  jaw_weight_.resize(n);
  thin_weight_.resize(n);
  for (int k = 0; k < 2; ++k) {
    lid_upper_[k] = Eigen::VectorXd::Zero(n);
    lid_lower_[k] = Eigen::VectorXd::Zero(n);
  }
  const double m = shape.mouth_height_mm;
  for (int v = 0; v < n; ++v) {
    Eigen::Vector3d b;
    surface_.Base(uv_[v].x(), uv_[v].y(), &b, nullptr);
    const double x = b.x(), y = b.y(), ax = std::abs(x);
    const double d = m - y;  // mm below the mouth line
    // Continuous field: rises below the mouth, the boundary climbs towards the ears.
    const double climb = 18.0 * Smoothstep(30.0, 70.0, ax);
    const double w_c = Smoothstep(-6.0 - climb, 28.0 - climb, d) * (1.0 - 0.35 * Smoothstep(55.0, 75.0, ax));
    // At the slit the lips separate: lower lip follows the jaw, upper lip does not.
    const double lambda = 1.0 - Smoothstep(shape.mouth_half_width_mm - 4.0, shape.mouth_half_width_mm + 6.0, ax);
    double w_lip;
    if (lower_lip_[v] || d > 0) {
      w_lip = 0.86 + 0.14 * Smoothstep(0.0, 25.0, d);
    } else {
      w_lip = 0.04 * std::exp(d / 4.0);
    }
    const double near_mouth = std::exp(-0.5 * std::pow((y - m) / 12.0, 2));
    const double blend = lambda * near_mouth;
    jaw_weight_[v] = std::clamp(blend * w_lip + (1.0 - blend) * w_c, 0.0, 1.0);
    thin_weight_[v] = jaw_weight_[v] * (1.0 - jaw_weight_[v]) * 4.0 * Smoothstep(20.0, 40.0, ax);
    int side;
    const double rho = surface_.EyeOpeningRadius(x, y, &side);
    const Eigen::Vector2d c = surface_.EyeCenterXY(side);
    const double lid = std::exp(-std::pow((rho - 1.0) / 0.45, 2)) * (rho >= 0.95 ? 1.0 : 0.0);
    if (y > c.y()) {
      lid_upper_[side][v] = lid;
    } else {
      lid_lower_[side][v] = lid;
    }
  }
}

void SynthFace::BuildParts() {
  const FaceShape& shape = surface_.shape();
  actor_.jaw_controls = {{"open", -0.1, 1.0}, {"lateral", -1.0, 1.0}, {"protrusion", -0.2, 1.0}};
  actor_.eye_yaw = {"yaw", -0.6, 0.6};
  actor_.eye_pitch = {"pitch", -0.45, 0.35};
  actor_.joint_rest_positions[int(Joint::kHead)] = Eigen::Vector3d::Zero();
  actor_.joint_rest_positions[int(Joint::kJaw)] = jaw_pivot_;
  // Eyeballs: the cornea apex sits just behind the lid surface at the opening centre.
  const int eye_segments = options_.vertices > 20000 ? 48 : 24;
  for (int side = 0; side < 2; ++side) {
    RigidPart part;
    part.name = side == 0 ? "eye_left" : "eye_right";
    part.joint = side == 0 ? Joint::kEyeLeft : Joint::kEyeRight;
    part.file = "parts/" + part.name + ".obj";
    part.is_eye = true;
    part.eye.eyeball_radius_mm = surface_.shape().eyeball_radius_mm;
    const Eigen::Vector3d center = morph_.Apply(surface_.EyeballCenter(side));
    if (!morph_.IsIdentity()) {
      // A character's eyeball: the morph's mean radial size change about the centre.
      const double r0 = part.eye.eyeball_radius_mm;
      double r1 = 0;
      for (int k = 0; k < 6; ++k) {
        r1 += (morph_.Apply(surface_.EyeballCenter(side) + r0 * (k % 2 ? -1.0 : 1.0) * Eigen::Vector3d::Unit(k / 2)) - center).norm() / 6.0;
      }
      const double f = r1 / r0;
      eye_follow_scale_[side] = f;
      EyeGeometry& g = part.eye;
      g.eyeball_radius_mm *= f;
      g.iris_radius_mm *= f;
      g.pupil_radius_mm *= f;
      g.iris_depth_mm *= f;
      g.cornea_radius_mm *= f;
      g.cornea_offset_mm *= f;
    }
    const double r = part.eye.eyeball_radius_mm;
    actor_.joint_rest_positions[int(part.joint)] = center;
    // UV sphere with poles on the gaze axis (+Z), so iris rings follow rows.
    const int rings = eye_segments / 2, segs = eye_segments;
    std::vector<Eigen::Vector3d> pts;
    pts.push_back(center + Eigen::Vector3d(0, 0, r));
    for (int i = 1; i < rings; ++i) {
      const double t = M_PI * i / rings;
      for (int j = 0; j < segs; ++j) {
        const double a = 2 * M_PI * j / segs;
        pts.push_back(center + r * Eigen::Vector3d(std::sin(t) * std::cos(a), std::sin(t) * std::sin(a), std::cos(t)));
      }
    }
    pts.push_back(center + Eigen::Vector3d(0, 0, -r));
    std::vector<Eigen::Vector3i> tris;
    for (int j = 0; j < segs; ++j) tris.emplace_back(0, 1 + j, 1 + (j + 1) % segs);
    for (int i = 0; i + 2 < rings; ++i) {
      for (int j = 0; j < segs; ++j) {
        const int a = 1 + i * segs + j, b = 1 + i * segs + (j + 1) % segs;
        const int c2 = a + segs, d = b + segs;
        tris.emplace_back(a, c2, d);
        tris.emplace_back(a, d, b);
      }
    }
    const int last = int(pts.size()) - 1, base = 1 + (rings - 2) * segs;
    for (int j = 0; j < segs; ++j) tris.emplace_back(last, base + (j + 1) % segs, base + j);
    part.mesh.vertices.resize(pts.size(), 3);
    for (size_t k = 0; k < pts.size(); ++k) part.mesh.vertices.row(k) = pts[k];
    part.mesh.faces.resize(tris.size(), 3);
    for (size_t k = 0; k < tris.size(); ++k) part.mesh.faces.row(k) = tris[k];
    actor_.parts.push_back(part);
  }
  // Teeth: closed arch bands behind the lips following a parabola in x-z.
  double u0, v0;
  SINEW_CHECK(surface_.Invert(0.0, shape.mouth_height_mm, &u0, &v0));
  const double lip_z = surface_.Point(u0, v0).z();
  const double front_z = lip_z - 8.5;
  const double half_width = shape.mouth_half_width_mm * 1.15;
  const int cols = 25;
  for (int which = 0; which < 2; ++which) {
    RigidPart part;
    part.name = which == 0 ? "teeth_upper" : "teeth_lower";
    part.joint = which == 0 ? Joint::kHead : Joint::kJaw;
    part.file = "parts/" + part.name + ".obj";
    const double m = shape.mouth_height_mm;
    // Incisal edges meet just below the mouth line; the lower row sits 1.2 mm behind.
    const double y_edge = which == 0 ? m - 1.5 : m - 1.0;
    const double y_root = which == 0 ? m + 8.5 : m - 10.0;
    const double z_shift = which == 0 ? 0.0 : -1.2;
    const double thickness = 6.0;
    std::vector<Eigen::Vector3d> pts;
    auto arch_z = [&](double x) { return front_z + z_shift - 0.022 * x * x; };
    // Four rings of the cross-section (front-edge, front-root, back-root, back-edge) per column.
    for (int i = 0; i < cols; ++i) {
      const double x = -half_width + 2.0 * half_width * i / (cols - 1);
      const double z = arch_z(x);
      const Eigen::Vector3d n_in = Eigen::Vector3d(0.044 * x, 0, -1).normalized();
      const Eigen::Vector3d f_edge(x, y_edge, z), f_root(x, y_root, z);
      pts.push_back(f_edge);
      pts.push_back(f_root);
      pts.push_back(f_root + thickness * n_in);
      pts.push_back(f_edge + thickness * n_in);
    }
    std::vector<Eigen::Vector3i> tris;
    const bool flip = which == 1;  // keep faces counter-clockwise seen from outside
    auto quad = [&](int a, int b, int c, int d) {
      if (flip) {
        tris.emplace_back(a, c, b);
        tris.emplace_back(a, d, c);
      } else {
        tris.emplace_back(a, b, c);
        tris.emplace_back(a, c, d);
      }
    };
    for (int i = 0; i + 1 < cols; ++i) {
      for (int k = 0; k < 4; ++k) {
        const int a = 4 * i + k, b = 4 * i + (k + 1) % 4;
        quad(a, a + 4, b + 4, b);
      }
    }
    const int e = 4 * (cols - 1);
    quad(0, 1, 2, 3);
    quad(e + 3, e + 2, e + 1, e);
    part.mesh.vertices.resize(pts.size(), 3);
    for (size_t k = 0; k < pts.size(); ++k) part.mesh.vertices.row(k) = pts[k];
    part.mesh.faces.resize(tris.size(), 3);
    for (size_t k = 0; k < tris.size(); ++k) part.mesh.faces.row(k) = tris[k];
    // Orient outwards: the front face normal must point to +Z.
    const Eigen::MatrixX3d fn = FaceNormals(part.mesh.vertices, part.mesh.faces);
    double front_dot = 0;
    for (int f = 0; f < fn.rows(); ++f) {
      const Eigen::Vector3d c = (part.mesh.vertices.row(part.mesh.faces(f, 0)) +
                                 part.mesh.vertices.row(part.mesh.faces(f, 1)) +
                                 part.mesh.vertices.row(part.mesh.faces(f, 2))) / 3.0;
      if (c.z() > arch_z(c.x()) - 0.5) front_dot += fn(f, 2);
    }
    if (front_dot < 0) part.mesh.faces.col(1).swap(part.mesh.faces.col(2));
    // A character's teeth: the morph of the actor's (orientation kept, the Jacobian is positive).
    for (int k = 0; k < part.mesh.vertices.rows(); ++k) {
      part.mesh.vertices.row(k) = morph_.Apply(part.mesh.vertices.row(k).transpose()).transpose();
    }
    actor_.parts.push_back(part);
  }
}

// ---------------------------------------------------------------------------------------------
// Actuators (DESIGN §6: ~40-60 anatomical actuators). Defined for the actor's left (+X) and
// mirrored; centre muscles once.

void SynthFace::BuildActuators() {
  const FaceShape& s = surface_.shape();
  const double m = s.mouth_height_mm, ey = s.eye_height_mm, ex = s.eye_spacing_mm;
  const double mw = s.mouth_half_width_mm;
  struct Def {
    const char* name;
    ActuatorType type;
    MuscleRegion region;
    bool bilateral;
    double ax, ay, ix, iy;  // attachment and insertion (linear) / centre and semi-axes (sphincter)
    double depth, width, amplitude, protrusion;
    int fibres;
    double spread;
  };
  using T = ActuatorType;
  const MuscleRegion L = MuscleRegion::kLower, U = MuscleRegion::kUpper;
  const std::vector<Def> defs = {
      // Lower face.
      {"zygomaticus_major", T::kLinear, L, true, 54, 12, mw + 2, m - 1, 12, 7, 9.0, 0, 3, 3.5},
      {"zygomaticus_minor", T::kLinear, L, true, 40, 8, 14, m + 6, 10, 5, 5.0, 0, 2, 3},
      {"levator_labii_superioris", T::kLinear, L, true, 24, 14, 10, m + 7, 10, 5, 5.0, 0, 2, 3},
      {"levator_labii_alaeque_nasi", T::kLinear, L, true, 10, 26, 13, -12, 8, 4, 4.0, 0, 2, 2.5},
      {"levator_anguli_oris", T::kLinear, L, true, 30, -8, mw, m + 2, 12, 5, 4.0, 0, 2, 3},
      {"risorius", T::kLinear, L, true, 64, m - 4, mw + 2, m, 8, 6, 6.0, 0, 2, 4},
      {"buccinator", T::kLinear, L, true, 52, m, mw + 1, m, 16, 7, 4.0, 0, 3, 4},
      {"depressor_anguli_oris", T::kLinear, L, true, 38, m - 42, mw + 1, m - 3, 8, 6, 5.0, 0, 2, 3.5},
      {"depressor_labii_inferioris", T::kLinear, L, true, 18, m - 38, 10, m - 6, 8, 5, 5.0, 0, 2, 3},
      {"mentalis", T::kLinear, L, true, 6, m - 30, 6, m - 14, 8, 5, 4.0, 0, 2, 2.5},
      {"platysma", T::kLinear, L, true, 26, m - 64, 30, m - 14, 6, 10, 4.0, 0, 3, 6},
      {"nasalis", T::kLinear, L, true, 6, 8, 14, -4, 6, 4, 2.0, 0, 1, 2},
      {"orbicularis_oris_upper", T::kSphincter, L, false, 0, m + 1, mw + 2, 12, 0, 0.35, 4.5, 5.0, 3, 3},
      {"orbicularis_oris_lower", T::kSphincter, L, false, 0, m - 1, mw + 2, 12, 0, 0.35, 4.5, 4.0, 3, 3},
      // Upper face.
      {"frontalis_medial", T::kLinear, U, true, 14, 98, 16, ey + 17, 8, 7, 8.0, 0, 2, 6},
      {"frontalis_lateral", T::kLinear, U, true, 30, 94, 40, ey + 15, 8, 8, 7.0, 0, 2, 7},
      {"corrugator_supercilii", T::kLinear, U, true, 8, ey + 10, 28, ey + 17, 10, 4, 5.0, 0, 2, 3},
      {"depressor_supercilii", T::kLinear, U, true, 13, ey + 1, 15, ey + 14, 8, 3, 3.0, 0, 1, 2},
      {"orbicularis_oculi_orbital", T::kSphincter, U, true, ex, ey, 20, 14, 0, 0.22, 4.0, 0.0, 3, 3},
      {"orbicularis_oculi_palpebral", T::kLidClose, U, true, ex, ey, 14, 6, 0, 0.3, 5.0, 0.0, 3, 2},
      {"levator_palpebrae", T::kLidRaise, U, true, ex, ey, 14, 6, 0, 0.3, 2.5, 0.0, 1, 2},
      {"procerus", T::kLinear, U, false, 0, ey - 8, 0, ey + 16, 8, 5, 4.0, 0, 2, 4},
  };
  for (const Def& d : defs) {
    for (int side = 0; side < (d.bilateral ? 2 : 1); ++side) {
      Actuator a;
      const double sx = side == 0 ? 1.0 : -1.0;
      a.name = std::string(d.name) + (d.bilateral ? (side == 0 ? "_L" : "_R") : "");
      a.mirror = d.bilateral ? std::string(d.name) + (side == 0 ? "_R" : "_L") : "";
      a.type = d.type;
      a.region = d.region;
      a.side = d.bilateral ? (side == 0 ? MuscleSide::kLeft : MuscleSide::kRight) : MuscleSide::kCenter;
      a.attachment_xy = Eigen::Vector2d(sx * d.ax, d.ay);
      // Keep linear attachments on the parameter domain (the head narrows towards the chin).
      double u_tmp, v_tmp;
      while (d.type == T::kLinear && !surface_.Invert(a.attachment_xy.x(), a.attachment_xy.y(), &u_tmp, &v_tmp)) {
        a.attachment_xy *= 0.97;
      }
      a.insertion_xy = d.type == T::kLinear ? Eigen::Vector2d(sx * d.ix, d.iy) : Eigen::Vector2d(d.ix, d.iy);
      a.attachment_depth_mm = d.depth;
      a.width_mm = d.width;
      a.amplitude_mm = d.amplitude;
      a.protrusion_mm = d.protrusion;
      a.fibres = d.fibres;
      a.fibre_spread_mm = d.spread;
      actuators_.push_back(a);
    }
  }
  // Supports and rest falloff weights.
  const int n = int(rest_.rows());
  for (Actuator& a : actuators_) {
    for (int v = 0; v < n; ++v) {
      Eigen::Vector3d b;
      surface_.Base(uv_[v].x(), uv_[v].y(), &b, nullptr);
      const Eigen::Vector2d p = b.head<2>();
      double w = 0.0;
      if (a.type == ActuatorType::kLinear) {
        const Eigen::Vector2d e = a.insertion_xy - a.attachment_xy;
        const double len = e.norm();
        const Eigen::Vector2d dir = e / len;
        const double t = (p - a.attachment_xy).dot(dir) / len;
        const double perp = std::abs((p - a.attachment_xy).dot(Eigen::Vector2d(-dir.y(), dir.x())));
        const double widen = a.width_mm * (0.6 + 0.6 * std::clamp(t, 0.0, 1.3));
        w = Smoothstep(0.2, 0.85, t) * (1.0 - Smoothstep(1.05, 1.35, t)) *
            std::exp(-0.5 * perp * perp / (widen * widen));
        // Mouth muscles act on one lip only where the slit separates them.
        if (a.region == MuscleRegion::kLower && std::abs(p.x()) < surface_.shape().mouth_half_width_mm) {
          const bool upper_target = a.insertion_xy.y() > m + 0.5;
          const bool lower_target = a.insertion_xy.y() < m - 0.5;
          const bool lower_side = lower_lip_[v] || p.y() < m;
          if ((upper_target && lower_side) || (lower_target && !lower_side)) {
            w *= Smoothstep(0.0, 10.0, std::abs(p.y() - m));
          }
        }
      } else {
        const Eigen::Vector2d c = a.attachment_xy;
        const double rho = std::hypot((p.x() - c.x()) / a.insertion_xy.x(), (p.y() - c.y()) / a.insertion_xy.y());
        if (a.type == ActuatorType::kSphincter) {
          w = std::exp(-0.5 * std::pow((rho - 0.9) / a.width_mm, 2)) * Smoothstep(0.0, 0.35, rho);
          if (a.name.rfind("orbicularis_oris", 0) == 0) {
            const bool upper = a.name == "orbicularis_oris_upper";
            const bool lower_side = lower_lip_[v] || p.y() < m;
            if (upper == lower_side) {
              // The other lip: nothing inside the slit, a smooth share at the corners.
              const double mw = surface_.shape().mouth_half_width_mm;
              const double inside = 1.0 - Smoothstep(mw - 4.0, mw + 4.0, std::abs(p.x()));
              w *= (1.0 - inside) * std::exp(-std::abs(p.y() - m) / 4.0);
            }
          }
        } else {
          const int eye_side = a.side == MuscleSide::kLeft ? 0 : 1;
          w = a.type == ActuatorType::kLidClose
                  ? lid_upper_[eye_side][v] + 0.3 * lid_lower_[eye_side][v]
                  : lid_upper_[eye_side][v];
        }
      }
      if (w > 1e-3) {
        a.support.push_back(v);
        a.weight.push_back(w);
      }
    }
  }
  // A character's muscles: amplitudes scale with the morph's local size change at the insertion
  // (linear) or centre (rings); ring and lid centres move with the morph.
  centre_xy_.resize(actuators_.size());
  for (size_t k = 0; k < actuators_.size(); ++k) {
    Actuator& a = actuators_[k];
    centre_xy_[k] = a.attachment_xy;
    if (morph_.IsIdentity()) continue;
    const Eigen::Vector2d at = a.type == ActuatorType::kLinear ? a.insertion_xy : a.attachment_xy;
    double u, v;
    if (!surface_.Invert(at.x(), at.y(), &u, &v)) continue;
    const Eigen::Vector3d p = surface_.Point(u, v);
    const double f = morph_.LocalScale(p);
    a.amplitude_mm *= f;
    a.protrusion_mm *= f;
    if (a.type != ActuatorType::kLinear) centre_xy_[k] = morph_.Apply(p).head<2>();
  }
}

// ---------------------------------------------------------------------------------------------
// Locating base-coordinate points on the mesh.

bool SynthFace::Locate(double x, double y, bool lower_side, SurfacePoint* point) const {
  double u, v;
  if (!surface_.Invert(x, y, &u, &v)) return false;
  const double fi = (u + 1.0) / 2.0 * (nu_ - 1);
  int i = std::clamp(int(std::floor(fi)), 0, nu_ - 2);
  int j = -1;
  for (int r = 0; r + 1 < nv_; ++r) {
    if (grid_v_[r] <= v && v <= grid_v_[r + 1]) {
      j = r;
      break;
    }
  }
  if (j < 0) return false;
  // Exactly on the mouth row: choose the cell on the requested side.
  if (j == mouth_row_ && lower_side && std::abs(v - grid_v_[mouth_row_]) < 1e-12 && j > 0) j = j - 1;
  const double s = fi - i;
  const double t = (v - grid_v_[j]) / (grid_v_[j + 1] - grid_v_[j]);
  const TriMesh& mesh = actor_.neutral;
  for (int k = 0; k < 2; ++k) {
    const int f = cell_faces_[(j * (nu_ - 1) + i) * 2 + k];
    if (f < 0) continue;
    // Barycentrics in the cell's (s, t) square.
    Eigen::Vector2d q[3];
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector2d uvc = uv_[mesh.faces(f, c)];
      q[c] = Eigen::Vector2d((uvc.x() + 1.0) / 2.0 * (nu_ - 1) - i,
                             (uvc.y() - grid_v_[j]) / (grid_v_[j + 1] - grid_v_[j]));
    }
    const Eigen::Vector2d e1 = q[1] - q[0], e2 = q[2] - q[0], r = Eigen::Vector2d(s, t) - q[0];
    const double det = e1.x() * e2.y() - e1.y() * e2.x();
    const double b1 = (r.x() * e2.y() - r.y() * e2.x()) / det;
    const double b2 = (e1.x() * r.y() - e1.y() * r.x()) / det;
    const double b0 = 1.0 - b1 - b2;
    if (b0 >= -1e-9 && b1 >= -1e-9 && b2 >= -1e-9) {
      point->triangle = f;
      point->barycentric = Eigen::Vector3d(std::max(0.0, b0), std::max(0.0, b1), std::max(0.0, b2));
      point->barycentric /= point->barycentric.sum();
      return true;
    }
  }
  return false;
}

int SynthFace::NearestVertex(double x, double y, bool lower_side) const {
  SurfacePoint p;
  for (double r = 0.0; r < 8.0; r += 0.5) {
    for (int k = 0; k < 8; ++k) {
      const double a = k * M_PI / 4;
      if (Locate(x + r * std::cos(a), y + r * std::sin(a), lower_side, &p)) {
        int best = 0;
        for (int c = 1; c < 3; ++c) {
          if (p.barycentric[c] > p.barycentric[best]) best = c;
        }
        return actor_.neutral.faces(p.triangle, best);
      }
      if (r == 0.0) break;
    }
  }
  SINEW_CHECK(false) << "no vertex near (" << x << ", " << y << ")";
  return 0;
}

// ---------------------------------------------------------------------------------------------
// Muscle curves: fibres along the actuators, then orthogonal volume curves (DESIGN §6).

void SynthFace::BuildMuscles() {
  struct Candidate {
    MuscleCurve curve;
    int pair = -1;  // index of the mirrored candidate or -1
  };
  const double m = surface_.shape().mouth_height_mm;
  auto make_curve = [&](const std::vector<Eigen::Vector2d>& xy, double depth, bool lower_lip_side,
                        MuscleCurve* c) {
    c->points.clear();
    for (const Eigen::Vector2d& p : xy) {
      SurfacePoint sp;
      bool ok = Locate(p.x(), p.y(), lower_lip_side, &sp);
      // Step out of holes towards the lip or lid side.
      for (int k = 1; !ok && k < 20; ++k) {
        const double dy = (lower_lip_side ? -0.4 : 0.4) * k;
        ok = Locate(p.x(), p.y() + dy, lower_lip_side, &sp);
      }
      if (!ok) continue;
      sp.depth_mm = -depth;
      c->points.push_back(sp);
    }
    return c->points.size() >= 2;
  };
  std::vector<Candidate> fibres, volumes;
  for (const Actuator& a : actuators_) {
    for (int f = 0; f < a.fibres; ++f) {
      const double offset = (f - 0.5 * (a.fibres - 1)) * a.fibre_spread_mm;
      std::vector<Eigen::Vector2d> xy;
      bool lower_side = false;
      Eigen::Vector2d mid, dir;
      if (a.type == ActuatorType::kLinear) {
        const Eigen::Vector2d e = (a.insertion_xy - a.attachment_xy).normalized();
        const Eigen::Vector2d n(-e.y(), e.x());
        const Eigen::Vector2d p0 = a.attachment_xy + 0.2 * (a.insertion_xy - a.attachment_xy) + offset * n;
        const Eigen::Vector2d p1 = a.insertion_xy + offset * n;
        for (int k = 0; k < 7; ++k) xy.push_back(p0 + (p1 - p0) * (k / 6.0));
        lower_side = a.insertion_xy.y() < m;
        mid = 0.5 * (p0 + p1);
        dir = n;
      } else if (a.type == ActuatorType::kSphincter) {
        const double scale = 0.8 + 0.25 * f;
        const Eigen::Vector2d c = a.attachment_xy, r = a.insertion_xy * scale;
        const bool mouth = a.name.rfind("orbicularis_oris", 0) == 0;
        const bool upper = a.name == "orbicularis_oris_upper";
        const int k_max = mouth ? 9 : 16;
        for (int k = 0; k <= k_max; ++k) {
          double ang;
          if (mouth) {
            ang = upper ? M_PI * k / k_max : -M_PI * k / k_max;
          } else {
            ang = 2 * M_PI * k / k_max;
          }
          Eigen::Vector2d p(c.x() + r.x() * std::cos(ang), c.y() + r.y() * std::sin(ang));
          if (mouth) p.y() = upper ? std::max(p.y(), m + 0.6) : std::min(p.y(), m - 0.6);
          xy.push_back(p);
        }
        lower_side = mouth && !upper;
        mid = mouth ? Eigen::Vector2d(c.x(), c.y() + (upper ? r.y() : -r.y()))
                    : Eigen::Vector2d(c.x(), c.y() + r.y());
        dir = Eigen::Vector2d(0, 1);
      } else {
        // Lid curves: arcs along the lid margin.
        const Eigen::Vector2d c = a.attachment_xy;
        const double lift = a.type == ActuatorType::kLidRaise ? 1.45 : 1.15 + 0.12 * f;
        const bool lower_lid = a.type == ActuatorType::kLidClose && f == 2;
        for (int k = 0; k <= 8; ++k) {
          const double ang = M_PI * (0.1 + 0.8 * k / 8.0);
          xy.emplace_back(c.x() + lift * kEyeOpeningHalfWidth * std::cos(ang),
                          c.y() + (lower_lid ? -1 : 1) * lift * kEyeOpeningHalfHeight * 1.3 * std::sin(ang) +
                              (lower_lid ? -1.5 : 0.8));
        }
        mid = xy[4];
        dir = Eigen::Vector2d(0, 1);
      }
      Candidate fc;
      fc.curve.name = a.name.substr(0, a.side == MuscleSide::kCenter ? std::string::npos : a.name.size() - 2) +
                      (a.fibres > 1 ? "_" + std::to_string(f + 1) : "") +
                      (a.side == MuscleSide::kLeft ? "_L" : a.side == MuscleSide::kRight ? "_R" : "");
      fc.curve.region = a.region;
      fc.curve.side = a.side;
      fc.curve.kind = a.type == ActuatorType::kLinear ? (a.fibres > 2 ? "sheet" : "fibre") : "sphincter";
      if (!make_curve(xy, 3.0 + 0.3 * f, lower_side, &fc.curve)) continue;
      fibres.push_back(fc);
      // The orthogonal "volume" curves across this fibre (paper §1), at several positions.
      for (double t : {0.5, 0.3, 0.7}) {
        Eigen::Vector2d centre = mid;
        if (a.type == ActuatorType::kLinear) {
          const Eigen::Vector2d p0 = xy.front(), p1 = xy.back();
          centre = p0 + t * (p1 - p0);
        } else if (t != 0.5) {
          centre = xy[size_t(t * (xy.size() - 1))];
        }
        std::vector<Eigen::Vector2d> vxy;
        for (int k = 0; k < 4; ++k) vxy.push_back(centre + dir * (-4.5 + 3.0 * k));
        Candidate vc;
        vc.curve.name = "volume_" + fc.curve.name + (t == 0.5 ? "" : t < 0.5 ? "_a" : "_b");
        vc.curve.region = a.region;
        vc.curve.side = a.side;
        vc.curve.kind = "volume";
        if (!make_curve(vxy, 4.0, lower_side, &vc.curve)) continue;
        vc.pair = t == 0.5 ? 0 : t < 0.5 ? 1 : 2;  // priority tier
        volumes.push_back(vc);
      }
    }
  }
  // Fill the requested count: fibres, then volume tiers (mid, then 1/3, then 2/3), keeping
  // left/right pairs together while there is room for both.
  std::vector<MuscleCurve> chosen;
  auto add_pool = [&](std::vector<Candidate>& pool, int tier) {
    for (size_t k = 0; k < pool.size() && int(chosen.size()) < options_.muscles; ++k) {
      if (tier >= 0 && pool[k].pair != tier) continue;
      MuscleCurve c = pool[k].curve;
      const bool left = c.side == MuscleSide::kLeft;
      if (c.side == MuscleSide::kRight) continue;  // added with its left partner
      if (left) {
        // Find the partner (same name with _R).
        std::string partner = c.name.substr(0, c.name.size() - 2) + "_R";
        const Candidate* p = nullptr;
        for (const Candidate& q : pool) {
          if (q.curve.name == partner) p = &q;
        }
        if (p && int(chosen.size()) + 2 <= options_.muscles) {
          c.mirror = partner;
          MuscleCurve r = p->curve;
          r.mirror = c.name;
          chosen.push_back(c);
          chosen.push_back(r);
          continue;
        }
        if (p) continue;  // no room for the pair
      }
      chosen.push_back(c);
    }
  };
  add_pool(fibres, -1);
  for (int tier = 0; tier < 3; ++tier) add_pool(volumes, tier);
  // Odd remainder: a single left curve without its partner.
  for (size_t k = 0; k < volumes.size() && int(chosen.size()) < options_.muscles; ++k) {
    bool used = false;
    for (const MuscleCurve& c : chosen) used |= c.name == volumes[k].curve.name;
    if (!used) chosen.push_back(volumes[k].curve);
  }
  if (int(chosen.size()) < options_.muscles) {
    SINEW_THROW_INPUT() << "--muscles: at most " << chosen.size()
                        << " curves fit this synthetic face, asked for " << options_.muscles;
  }
  actor_.muscles.curves = chosen;
}

// ---------------------------------------------------------------------------------------------
// Markers: denser at the mouth and eyes; a few stable ones (DESIGN §6).

void SynthFace::BuildMarkers() {
  const FaceShape& s = surface_.shape();
  const double m = s.mouth_height_mm;
  Random rng = Random(options_.seed).Fork(101);
  auto region_of = [&](double x, double y) -> std::string {
    const double ax = std::abs(x);
    int side;
    const double rho = surface_.EyeOpeningRadius(x, y, &side);
    if (rho < 2.0) return side == 0 ? "eye_left" : "eye_right";
    if (std::abs(y - m) < 10 && ax < s.mouth_half_width_mm + 6) return "mouth";
    if (y > s.eye_height_mm + 8 && y < s.eye_height_mm + 26 && ax < 60) return "brow";
    if (y > s.eye_height_mm + 26) return "forehead";
    if (ax < 16 && y > m + 12 && y < s.eye_height_mm) return "nose";
    if (y < m - 10) return "jaw";
    return "cheek";
  };
  std::vector<MarkerDefinition> markers;
  auto add = [&](const std::string& name, double x, double y, bool stable, bool lower_side) {
    MarkerDefinition d;
    d.name = name;
    if (!Locate(x, y, lower_side, &d.surface)) return false;
    // Painted dots lie on the skin: the plates draw them there, so the marker is the dot's
    // centre. (Offsets are for physical markers with a radius.)
    d.surface.depth_mm = 0.0;
    d.stable = stable;
    d.region = stable ? "stable" : region_of(x, y);
    markers.push_back(d);
    return true;
  };
  // Stable markers: nose bridge and upper forehead, where no actuator, lid or jaw reaches (the
  // temples of this face lie in the frontalis and orbicularis oculi falloffs).
  const double ey = s.eye_height_mm;
  const std::vector<std::pair<std::string, Eigen::Vector2d>> stable = {
      {"stable_nose_bridge", {0, ey - 12}}, {"stable_forehead_C", {0, 92}},
      {"stable_forehead_L", {18, 90}},     {"stable_forehead_R", {-18, 90}},
      {"stable_forehead_LL", {34, 86}},    {"stable_forehead_RR", {-34, 86}}};
  for (const auto& [name, p] : stable) {
    if (int(markers.size()) < options_.markers) SINEW_CHECK(add(name, p.x(), p.y(), true, false)) << name;
  }
  // Candidates on a jittered grid inside the face mask, away from holes and the lip seam.
  std::vector<Eigen::Vector2d> cand;
  std::vector<double> density;
  for (double y = -92; y <= 82; y += 1.6) {
    for (double x = -62; x <= 62; x += 1.6) {
      const double px = x + rng.Uniform(-0.6, 0.6), py = y + rng.Uniform(-0.6, 0.6);
      if (std::pow(px / 64.0, 2) + std::pow((py + 2) / 94.0, 2) > 1.0) continue;
      if (surface_.EyeOpeningRadius(px, py) < 1.25) continue;
      if (std::abs(py - m) < 1.4 && std::abs(px) < s.mouth_half_width_mm + 1) continue;
      const double mouth = std::exp(-0.5 * (std::pow(px / 30.0, 2) + std::pow((py - m) / 14.0, 2)));
      const double eyes = std::exp(-0.5 * std::pow((surface_.EyeOpeningRadius(px, py) - 1.0) / 1.1, 2));
      cand.emplace_back(px, py);
      density.push_back(1.0 + 3.0 * mouth + 2.0 * eyes);
    }
  }
  // Weighted farthest-point sampling: spacing shrinks where density is high.
  std::vector<double> dist(cand.size(), std::numeric_limits<double>::infinity());
  auto update = [&](const Eigen::Vector2d& p) {
    for (size_t k = 0; k < cand.size(); ++k) dist[k] = std::min(dist[k], (cand[k] - p).norm());
  };
  for (const auto& [name, p] : stable) update(p);
  int index = 0;
  while (int(markers.size()) < options_.markers) {
    size_t best = 0;
    double best_score = -1;
    for (size_t k = 0; k < cand.size(); ++k) {
      const double score = dist[k] * std::sqrt(density[k]);
      if (score > best_score) {
        best_score = score;
        best = k;
      }
    }
    if (best_score <= 0) SINEW_THROW_INPUT() << "--markers: too many markers for this face";
    const Eigen::Vector2d p = cand[best];
    update(p);
    const bool lower_side = p.y() < m;
    char name[32];
    std::snprintf(name, sizeof(name), "m%03d", index++);
    add(name, p.x(), p.y(), false, lower_side);
  }
  actor_.markers.markers = markers;
}

// 68 landmarks in Multi-PIE order; "right" is the subject's right (-X).
void SynthFace::BuildLandmarks() {
  const FaceShape& s = surface_.shape();
  const double m = s.mouth_height_mm, ey = s.eye_height_mm, ex = s.eye_spacing_mm;
  const double mw = s.mouth_half_width_mm;
  std::vector<std::tuple<double, double, bool>> pts;
  for (int k = 0; k < 17; ++k) {  // 0-16 jaw line, subject's right to left
    const double a = -0.15 + (M_PI + 0.3) * k / 16.0;
    pts.emplace_back(-62.0 * std::cos(a), 12.0 - 88.0 * std::sin(a) * (a > 0 && a < M_PI ? 1 : 1), false);
  }
  for (int side : {1, 0}) {  // 17-21 right brow, 22-26 left brow (each from lateral/medial order)
    for (int k = 0; k < 5; ++k) {
      const double t = side == 1 ? k / 4.0 : 1.0 - k / 4.0;  // right brow: lateral -> medial
      const double x = (side == 1 ? -1 : 1) * (52.0 - 38.0 * t);
      pts.emplace_back(side == 1 ? x : -x * 1.0 * -1.0, ey + 14.0 + 4.0 * std::sin(M_PI * t), false);
    }
  }
  // Fix the left brow order: medial -> lateral.
  for (int k = 0; k < 5; ++k) {
    const double t = k / 4.0;
    std::get<0>(pts[22 + k]) = 14.0 + 38.0 * t;
    std::get<1>(pts[22 + k]) = ey + 14.0 + 4.0 * std::sin(M_PI * (1 - t));
  }
  for (int k = 0; k < 4; ++k) pts.emplace_back(0.0, ey - 4.0 - 9.0 * k, false);  // 27-30
  for (int k = 0; k < 5; ++k) pts.emplace_back(-9.0 + 4.5 * k, -11.0 - (k == 2 ? 1.0 : 0.0), false);
  auto eye = [&](double cx, bool right) {  // 6 points, lateral corner first for the right eye
    const double hw = kEyeOpeningHalfWidth + 0.8, hh = kEyeOpeningHalfHeight + 0.8;
    const double sgn = right ? -1.0 : 1.0;
    std::vector<std::pair<double, double>> e = {
        {cx + sgn * hw, ey + 1.2}, {cx + sgn * hw * 0.35, ey + hh}, {cx - sgn * hw * 0.35, ey + hh},
        {cx - sgn * hw, ey - 1.2}, {cx - sgn * hw * 0.35, ey - hh}, {cx + sgn * hw * 0.35, ey - hh}};
    if (!right) {  // left eye starts at the inner (medial) corner
      e = {{cx - hw, ey - 1.2}, {cx - hw * 0.35, ey + hh}, {cx + hw * 0.35, ey + hh},
           {cx + hw, ey + 1.2}, {cx + hw * 0.35, ey - hh}, {cx - hw * 0.35, ey - hh}};
    }
    for (auto& p : e) pts.emplace_back(p.first, p.second, false);
  };
  eye(-ex, true);
  eye(ex, false);
  // 48-59 outer lip: right corner, upper lip to the left corner, lower lip back.
  for (int k = 0; k <= 6; ++k) {
    const double x = -mw + 2.0 * mw * k / 6.0;
    pts.emplace_back(x, (k == 0 || k == 6) ? m : m + 7.5 * std::sin(M_PI * k / 6.0), false);
  }
  for (int k = 1; k <= 5; ++k) {
    const double x = mw - 2.0 * mw * k / 6.0;
    pts.emplace_back(x, m - 8.5 * std::sin(M_PI * k / 6.0), true);
  }
  // 60-67 inner lip.
  pts.emplace_back(-mw + 3.0, m, false);
  for (int k = 1; k <= 3; ++k) pts.emplace_back(-mw + 3.0 + (2.0 * mw - 6.0) * k / 4.0, m + 0.2, false);
  pts.emplace_back(mw - 3.0, m, false);
  for (int k = 1; k <= 3; ++k) pts.emplace_back(mw - 3.0 - (2.0 * mw - 6.0) * k / 4.0, m - 0.2, true);
  SINEW_CHECK_EQ(pts.size(), size_t(68));
  actor_.landmarks.clear();
  for (const auto& [x, y, lower] : pts) actor_.landmarks.push_back(NearestVertex(x, y, lower));
}

// ---------------------------------------------------------------------------------------------
// Ground-truth physics.

Eigen::Vector3d SynthFace::ClampJaw(const Eigen::Vector3d& c) const {
  Eigen::Vector3d out;
  out[1] = std::clamp(c[1], -1.0, 1.0);
  out[2] = std::clamp(c[2], -0.2, 1.0);
  // Posselt-like envelope: less opening with lateral excursion or protrusion.
  const double open_max = 1.0 - 0.3 * std::abs(out[1]) - 0.15 * std::max(0.0, out[2]);
  out[0] = std::clamp(c[0], -0.1, open_max);
  return out;
}

Rigid3d SynthFace::JawTransform(const Eigen::Vector3d& controls) const {
  const Eigen::Vector3d c = ClampJaw(controls);
  const double theta = c[0] * kMaxOpenDeg * kDeg;
  // Condyle translation along the articular eminence after ~11° (smooth onset).
  const double delta = 1.2 * kDeg;
  const double onset = kCondyleOnsetDeg * kDeg;
  // Softplus onset, shifted so the rest pose is exactly the identity.
  const double slide = delta * (std::log1p(std::exp((theta - onset) / delta)) - std::log1p(std::exp(-onset / delta)));
  const double slide_mm = kCondyleSlideMm * slide / ((kMaxOpenDeg - kCondyleOnsetDeg) * kDeg);
  const Eigen::Vector3d eminence = Eigen::Vector3d(0, -0.45, 1).normalized();
  const double lateral = c[1] * 6.0 * kDeg;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(lateral, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(0.04 * c[1] * c[0], Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  const Eigen::Vector3d t = slide_mm * eminence + c[2] * Eigen::Vector3d(0, -1.5, 7.0) +
                            Eigen::Vector3d(1.6 * c[1], 0, 0);
  // x' = R (x - pivot) + pivot + t.
  return Rigid3d(R, jaw_pivot_ + t - R * jaw_pivot_);
}

Eigen::Vector3d SynthFace::IncisorTip(const Eigen::Vector3d& controls) const {
  const RigidPart* lower = actor_.FindPart("teeth_lower");
  // Highest front-centre point of the lower teeth.
  Eigen::Vector3d tip = lower->mesh.vertices.row(0);
  double best = -1e9;
  for (int v = 0; v < lower->mesh.vertices.rows(); ++v) {
    const Eigen::Vector3d p = lower->mesh.vertices.row(v);
    const double score = p.z() + p.y() - 10.0 * std::abs(p.x());
    if (score > best) {
      best = score;
      tip = p;
    }
  }
  return JawTransform(controls) * tip;
}

std::vector<Rigid3d> SynthFace::JointTransforms(const FaceState& state) const {
  std::vector<Rigid3d> t(kNumJoints);
  t[int(Joint::kJaw)] = JawTransform(state.jaw);
  for (int side = 0; side < 2; ++side) {
    const Eigen::Vector2d& e = side == 0 ? state.eye_left : state.eye_right;
    const Eigen::Vector3d c = actor_.joint_rest_positions[int(side == 0 ? Joint::kEyeLeft : Joint::kEyeRight)];
    const Eigen::Matrix3d R = YawPitchToRotation(e.x(), e.y());
    t[int(side == 0 ? Joint::kEyeLeft : Joint::kEyeRight)] = Rigid3d(R, c - R * c);
  }
  return t;
}

FramePose SynthFace::Pose(const FaceState& state) const {
  FramePose p;
  p.has_jaw_controls = true;
  p.jaw_controls = ClampJaw(state.jaw);
  const Rigid3d J = JawTransform(state.jaw);
  // Stored about the pivot: x' = R (x - pivot) + pivot + t  =>  t = J.t - pivot + R pivot.
  const Eigen::Vector3d aa = RotationToAxisAngle(J.rotation);
  const Eigen::Vector3d t = J.translation - jaw_pivot_ + J.rotation * jaw_pivot_;
  p.jaw_transform << aa, t;
  p.eye_left = state.eye_left;
  p.eye_right = state.eye_right;
  return p;
}

Eigen::MatrixX3d SynthFace::Evaluate(const FaceState& state) const {
  const int n = int(rest_.rows());
  SINEW_CHECK_EQ(state.activation.size(), num_actuators());
  Eigen::MatrixX3d d = Eigen::MatrixX3d::Zero(n, 3);
  // 1. Lid follow: the lids track the eye's pitch (and a little its yaw).
  for (int side = 0; side < 2; ++side) {
    const Eigen::Vector2d& e = side == 0 ? state.eye_left : state.eye_right;
    for (int v = 0; v < n; ++v) {
      const double up = lid_upper_[side][v], lo = lid_lower_[side][v];
      if (up + lo == 0) continue;
      d(v, 1) += (0.55 * up + 0.3 * lo) * e.y() * (12.0 * eye_follow_scale_[side]);
      d(v, 0) += 0.12 * (up + lo) * e.x() * (12.0 * eye_follow_scale_[side]);
    }
  }
  // 2. Actuators in sequence: each pulls from where the previous ones left the skin.
  for (int k = 0; k < num_actuators(); ++k) {
    const double s = Saturate(state.activation[k]);
    if (s <= 0.0) continue;
    const Actuator& a = actuators_[k];
    Eigen::Vector3d anchor;
    if (a.type == ActuatorType::kLinear) {
      double u, v;
      SINEW_CHECK(surface_.Invert(a.attachment_xy.x(), a.attachment_xy.y(), &u, &v));
      Eigen::Vector3d n0;
      surface_.Base(u, v, nullptr, &n0);
      anchor = morph_.Apply(surface_.Point(u, v) - a.attachment_depth_mm * n0);
    }
    for (size_t i = 0; i < a.support.size(); ++i) {
      const int v = a.support[i];
      const double w = s * a.weight[i];
      const Eigen::Vector3d p = rest_.row(v).transpose() + d.row(v).transpose();
      Eigen::Vector3d step;
      switch (a.type) {
        case ActuatorType::kLinear:
          step = a.amplitude_mm * w * (anchor - p).normalized();
          break;
        case ActuatorType::kSphincter: {
          // Pull towards the centre line (mouth) or centre (eye), push forward (pucker).
          Eigen::Vector3d to_c(centre_xy_[k].x() - p.x(), centre_xy_[k].y() - p.y(), 0);
          if (a.name.rfind("orbicularis_oris", 0) == 0) to_c.y() *= 1.6;
          const double len = to_c.norm();
          step = len > 1e-9 ? Eigen::Vector3d(a.amplitude_mm * w * to_c / std::max(len, 6.0))
                            : Eigen::Vector3d::Zero();
          step.z() += a.protrusion_mm * w;
          break;
        }
        case ActuatorType::kLidClose:
          step = Eigen::Vector3d(0, -a.amplitude_mm * w * (p.y() > centre_xy_[k].y() ? 1.0 : -0.3), 0);
          break;
        case ActuatorType::kLidRaise:
          step = Eigen::Vector3d(0, a.amplitude_mm * w, 0);
          break;
      }
      d.row(v) += step.transpose();
    }
  }
  // 3. Sliding over the skull: the tangential part moves along the surface (second order in
  //    parameter space), the normal part lifts off it.
  Eigen::MatrixX3d x(n, 3);
  for (int v = 0; v < n; ++v) {
    const Eigen::Vector3d dv = d.row(v).transpose();
    const Eigen::Vector3d nv = normal_.row(v).transpose();
    const double dn = dv.dot(nv);
    const Eigen::Vector2d duv = tangent_pinv_[v] * (dv - dn * nv);
    const double a = duv.x(), b = duv.y();
    if (dv.squaredNorm() > 0.25) {
      // Large slides follow the skull surface exactly (lids over the eyeball, brows over the
      // ridge); the rest-pose offset of the lip seam rides along.
      const Eigen::Vector3d seam = rest_.row(v).transpose() - Point(uv_[v].x(), uv_[v].y());
      x.row(v) = (Point(uv_[v].x() + a, uv_[v].y() + b) + seam + dn * nv).transpose();
    } else {
      x.row(v) = rest_.row(v) + a * tangent_u_.row(v) + b * tangent_v_.row(v) +
                 0.5 * (a * a * suu_.row(v) + 2 * a * b * suv_.row(v) + b * b * svv_.row(v)) +
                 dn * nv.transpose();
    }
  }
  // 4. Volume-preserving bulge: compressed skin thickens outwards, stretched skin thins.
  {
    const Eigen::VectorXd area = VertexAreas(x, actor_.neutral.faces);
    for (int v = 0; v < n; ++v) {
      if (area[v] <= 0 || rest_area_[v] <= 0) continue;
      const double r = std::clamp(rest_area_[v] / area[v] - 1.0, -0.4, 0.8);
      x.row(v) += 1.6 * r * normal_.row(v);
    }
  }
  // 5. Jaw: screw-interpolated skinning (rotation angle and translation scaled by the weight),
  //    with thinning of the stretched cheeks.
  const Rigid3d J = JawTransform(state.jaw);
  const Eigen::Vector3d aa = RotationToAxisAngle(J.rotation);
  const Eigen::Vector3d t = J.translation - jaw_pivot_ + J.rotation * jaw_pivot_;
  const double open = std::max(0.0, ClampJaw(state.jaw)[0]);
  for (int v = 0; v < n; ++v) {
    const double w = jaw_weight_[v];
    if (w <= 0) continue;
    const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(w * aa));
    const Eigen::Vector3d p = x.row(v).transpose();
    // Written as an offset so that the rest pose reproduces the neutral bit for bit.
    x.row(v) = (p + (R - Eigen::Matrix3d::Identity()) * (p - jaw_pivot_) + w * t).transpose() -
               2.0 * thin_weight_[v] * open * normal_.row(v);
  }
  return x;
}

}  // namespace sinew::synth
