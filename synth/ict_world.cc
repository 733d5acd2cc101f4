#include "synth/ict_world.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "capture/c3d.h"
#include "capture/marker_layout.h"
#include "capture/stabilization.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/logging.h"
#include "core/npy.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/random.h"
#include "model/head_delivery.h"

namespace sinew::synth {

namespace {

// ICT's README vertex ranges (inclusive).
constexpr int kLowerTeethBegin = 19247, kLowerTeethEnd = 21450;
constexpr int kGumsBegin = 14062, kGumsEnd = 17038;
constexpr int kEyeBegin[2] = {21451, 23021}, kEyeEnd[2] = {23020, 24590}, kScleraCount = 770;

Eigen::MatrixX3d DeltaRow(const NpyArray& a, int k, double scale) {
  const int n = int(a.shape[1]);
  Eigen::MatrixX3d D(n, 3);
  for (int v = 0; v < n; ++v)
    for (int c = 0; c < 3; ++c) D(v, c) = scale * a.At((int64_t(k) * n + v) * 3 + c);
  return D;
}

Eigen::Vector3d FitSphereCentre(const Eigen::MatrixX3d& P);

double Saturate(double a) { return std::tanh(1.5 * a) / std::tanh(1.5); }

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

}  // namespace

void IctWorldOptions::Check() const {
  if (ict_dir.empty() || !FileExists(JoinPath(ict_dir, "generic_neutral_mesh.obj"))) {
    SINEW_THROW_INPUT() << "--ict: '" << ict_dir << "' is not an ICT-FaceKit folder (expected "
                        << "generic_neutral_mesh.obj, expression_deltas.npy, identity_deltas.npy, "
                        << "expression_names.json, vertex_indices.json)";
  }
  morph.Check();
  if (identity_modes < 0 || identity_modes > 50) {
    SINEW_THROW_INPUT() << "identity_modes: expected 0..50, got " << identity_modes;
  }
  if (!(identity_range >= 0)) SINEW_THROW_INPUT() << "identity_range: expected >= 0, got " << identity_range;
}

IctWorld::IctWorld(const IctWorldOptions& options) : options_(options) {
  options_.Check();
  const std::string& d = options_.ict_dir;
  const ObjFile obj = ReadObjFile(JoinPath(d, "generic_neutral_mesh.obj"), 10.0);
  mesh_ = obj.mesh;
  neutral_ = mesh_.vertices;
  const int n = int(neutral_.rows());
  if (options_.person_seed != 0 && options_.identity_modes > 0) {
    const NpyArray identity = ReadNpy(JoinPath(d, "identity_deltas.npy"));
    Random rng(options_.person_seed);
    for (int k = 0; k < options_.identity_modes; ++k)
      neutral_ += rng.Uniform(-options_.identity_range, options_.identity_range) * DeltaRow(identity, k, 10.0);
  }
  mesh_.vertices = neutral_;
  const Json names = ReadJson(JoinPath(d, "expression_names.json"));
  const NpyArray expressions = ReadNpy(JoinPath(d, "expression_deltas.npy"));
  for (size_t k = 0; k < names.size(); ++k) {
    names_.push_back(names[k].get<std::string>());
    deltas_.push_back(DeltaRow(expressions, int(k), 10.0));
  }
  if (!options_.morph.IsIdentity()) {
    CharacterMorph m = options_.morph;
    for (int s = 0; s < 2; ++s) m.eye_centre[s] = FitSphereCentre(neutral_.middleRows(kEyeBegin[s], kScleraCount));
    const std::vector<int> lm = ReadJson(JoinPath(d, "vertex_indices.json"))["idx_to_landmark_verts"].get<std::vector<int>>();
    m.mouth_centre.setZero();
    for (int k = 48; k < 68; ++k) m.mouth_centre += neutral_.row(lm[k]).transpose() / 20.0;
    Eigen::MatrixX3d morphed(n, 3);
    for (int v = 0; v < n; ++v) morphed.row(v) = m.Apply(neutral_.row(v).transpose()).transpose();
    for (Eigen::MatrixX3d& delta : deltas_) {
      for (int v = 0; v < n; ++v) {
        if (delta.row(v).squaredNorm() == 0.0) continue;
        delta.row(v) = m.Apply((neutral_.row(v) + delta.row(v)).transpose()).transpose() - morphed.row(v);
      }
    }
    neutral_ = morphed;
    mesh_.vertices = neutral_;
  }
  jaw_open_ = Expression("jawOpen");
  SINEW_CHECK(jaw_open_ >= 0);
  const char* look[4] = {"eyeLookUp", "eyeLookDown", "eyeLookIn", "eyeLookOut"};
  for (int s = 0; s < 2; ++s) {
    for (int k = 0; k < 4; ++k) look_[s][k] = Expression(std::string(look[k]) + (s == 0 ? "_L" : "_R"));
    blink_[s] = Expression(s == 0 ? "eyeBlink_L" : "eyeBlink_R");
  }

  // The hinge of jawOpen: the lower teeth's rigid motion.
  const int teeth = kLowerTeethEnd - kLowerTeethBegin + 1;
  const Eigen::MatrixX3d rest = neutral_.middleRows(kLowerTeethBegin, teeth);
  const Hinge h = FitHinge(rest, rest + deltas_[jaw_open_].middleRows(kLowerTeethBegin, teeth),
                           Eigen::Vector3d(0, rest.col(1).mean(), rest.col(2).minCoeff()));
  hinge_point_ = h.point;
  hinge_point_.x() = 0.0;
  reference_open_ = h.angle;
  // Jaw weights: the fraction of the rigid jawOpen motion each vertex follows, and the sculpted
  // rest of jawOpen per radian of opening.
  const Rigid3d open = JawTransform(Eigen::Vector3d(reference_open_, 0, 0));
  jaw_weight_ = Eigen::VectorXd::Zero(n);
  jaw_detail_ = Eigen::MatrixX3d::Zero(n, 3);
  for (int v = 0; v < n; ++v) {
    const Eigen::Vector3d x = neutral_.row(v).transpose();
    const Eigen::Vector3d rigid = open * x - x;
    const Eigen::Vector3d sculpted = deltas_[jaw_open_].row(v).transpose();
    double w = rigid.squaredNorm() > 1.0 ? std::clamp(sculpted.dot(rigid) / rigid.squaredNorm(), 0.0, 1.0) : 0.0;
    if (v >= kLowerTeethBegin && v <= kLowerTeethEnd) w = 1.0;
    jaw_weight_[v] = w;
    jaw_detail_.row(v) = (sculpted - w * rigid).transpose() / reference_open_;
  }
  for (int v = kLowerTeethBegin; v <= kLowerTeethEnd; ++v) jaw_detail_.row(v).setZero();
  // Tissue limit: a little more than the largest single-shape displacement.
  limit_mm_ = Eigen::VectorXd::Constant(n, 0.05);
  for (size_t k = 0; k < deltas_.size(); ++k) {
    if (IsRigDriven(int(k))) continue;
    limit_mm_ = limit_mm_.cwiseMax(1.15 * deltas_[k].rowwise().norm());
  }
  // Skin graph, normals, the skull region (forehead and scalp, above the brows) and lip contact.
  const TriMesh skin = SubMesh(mesh_, [] {
    std::vector<int> ids(kSkinVertices);
    for (int v = 0; v < kSkinVertices; ++v) ids[v] = v;
    return ids;
  }());
  skin_normals_ = VertexNormals(skin.vertices, skin.faces);
  neighbours_.assign(kSkinVertices, {});
  for (int f = 0; f < skin.faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      neighbours_[skin.faces(f, k)].push_back(skin.faces(f, (k + 1) % 3));
      neighbours_[skin.faces(f, (k + 1) % 3)].push_back(skin.faces(f, k));
    }
  for (auto& nb : neighbours_) {
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
  }
  const Json indices = ReadJson(JoinPath(d, "vertex_indices.json"));
  const std::vector<int> landmarks = indices["idx_to_landmark_verts"].get<std::vector<int>>();
  double brow_y = -1e9;
  for (int k = 17; k <= 26; ++k) brow_y = std::max(brow_y, neutral_(landmarks[k], 1));
  skull_weight_ = Eigen::VectorXd::Zero(n);
  for (int v = 0; v < kSkinVertices; ++v) skull_weight_[v] = Smoothstep((neutral_(v, 1) - brow_y) / 15.0);
  // Lip contact: lip vertices near the inner-lip landmarks, upper (61-63) and lower (65-67).
  std::vector<int> upper, lower;
  auto near_any = [&](int v, std::initializer_list<int> lms) {
    for (int k : lms)
      if ((neutral_.row(v) - neutral_.row(landmarks[k])).norm() < 12.0) return true;
    return false;
  };
  for (int v = 0; v < kSkinVertices; ++v) {
    if (near_any(v, {61, 62, 63}) && neutral_(v, 1) > neutral_(landmarks[62], 1) - 0.5) upper.push_back(v);
    if (near_any(v, {65, 66, 67}) && neutral_(v, 1) < neutral_(landmarks[66], 1) + 0.5) lower.push_back(v);
  }
  // The inner-lip landmarks face each other (61-67, 62-66, 63-65); each other lower-lip vertex
  // meets the upper-lip vertex above it (nearest in x and z at rest).
  for (int l : lower) {
    int best = -1;
    double best_d = 3.0;
    for (int u : upper) {
      const double dx = neutral_(u, 0) - neutral_(l, 0), dz = neutral_(u, 2) - neutral_(l, 2);
      const double dd = std::hypot(dx, dz);
      if (dd < best_d && neutral_(u, 1) >= neutral_(l, 1) && u != l) {
        best_d = dd;
        best = u;
      }
    }
    if (best >= 0) lip_pairs_.emplace_back(best, l);
  }
  for (int k : {61, 62, 63}) lip_pairs_.emplace_back(landmarks[k], landmarks[128 - k]);
  for (int s = 0; s < 2; ++s) {
    eye_centre_[s] = FitSphereCentre(neutral_.middleRows(kEyeBegin[s], kScleraCount));
  }
}

namespace {

Eigen::Vector3d FitSphereCentre(const Eigen::MatrixX3d& P) {
  Eigen::MatrixXd A(P.rows(), 4);
  Eigen::VectorXd b(P.rows());
  for (int i = 0; i < P.rows(); ++i) {
    A.row(i) << 2 * P(i, 0), 2 * P(i, 1), 2 * P(i, 2), 1.0;
    b[i] = P.row(i).squaredNorm();
  }
  return A.colPivHouseholderQr().solve(b).head<3>();
}

}  // namespace

int IctWorld::Expression(const std::string& name) const {
  for (size_t k = 0; k < names_.size(); ++k)
    if (names_[k] == name) return int(k);
  return -1;
}

bool IctWorld::IsRigDriven(int k) const {
  const std::string& n = names_[k];
  return n.rfind("jaw", 0) == 0 || n.rfind("eyeLook", 0) == 0;
}

IctState IctWorld::Neutral() const {
  IctState s;
  s.activation = Eigen::VectorXd::Zero(int(names_.size()));
  return s;
}

Rigid3d IctWorld::JawTransform(const Eigen::Vector3d& jaw) const {
  // Hinge rotation (chin down for positive opening: about -X seen from the jaw's motion in ICT)
  // about the hinge, lateral rotation about +Y through it, then the condyles slide forward and
  // down along the eminence beyond a third of the reference opening, plus protrusion.
  const double open = jaw[0];
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(open, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(jaw[1], Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d R = Ry * Rx;
  const double slide = 4.0 * std::pow(Smoothstep(open / reference_open_ - 0.33), 1.5);
  const Eigen::Vector3d t = Eigen::Vector3d(0, -0.35 * slide, slide + jaw[2]);
  return Rigid3d(R, hinge_point_ + t - R * hinge_point_);
}

Eigen::Matrix3d IctWorld::EyeRotation(const Eigen::Vector2d& yp) const {
  return YawPitchToRotation<double>(yp[0], yp[1]);
}

Eigen::MatrixX3d IctWorld::Evaluate(const IctState& state) const {
  const int n = num_vertices();
  SINEW_CHECK(state.activation.size() == int(names_.size()));
  // Free shapes with saturating responses, lids following the gaze.
  Eigen::VectorXd r = Eigen::VectorXd::Zero(int(names_.size()));
  for (int k = 0; k < int(names_.size()); ++k)
    if (!IsRigDriven(k)) r[k] = Saturate(std::clamp(state.activation[k], 0.0, 1.0));
  for (int s = 0; s < 2; ++s) {
    const Eigen::Vector2d& e = s == 0 ? state.eye_left : state.eye_right;
    // yaw > 0 looks towards +X: outwards for the left eye, inwards for the right.
    const double out = s == 0 ? e[0] : -e[0];
    r[look_[s][0]] = Saturate(std::clamp(e[1] / 0.45, 0.0, 1.0));
    r[look_[s][1]] = Saturate(std::clamp(-e[1] / 0.45, 0.0, 1.0));
    r[look_[s][2]] = Saturate(std::clamp(-out / 0.6, 0.0, 1.0));
    r[look_[s][3]] = Saturate(std::clamp(out / 0.6, 0.0, 1.0));
  }
  Eigen::MatrixX3d D = Eigen::MatrixX3d::Zero(n, 3);
  for (int k = 0; k < int(names_.size()); ++k)
    if (r[k] != 0.0 && k != jaw_open_ && names_[k].rfind("jaw", 0) != 0) D += r[k] * deltas_[k];
  // Tissue limit.
  for (int v = 0; v < n; ++v) {
    const double len = D.row(v).norm();
    if (len > 1e-12) D.row(v) *= limit_mm_[v] * std::tanh(len / limit_mm_[v]) / len;
  }
  // Volume: compressed skin bulges along its normal; the skull holds the forehead and scalp.
  Eigen::MatrixX3d bulge = Eigen::MatrixX3d::Zero(n, 3);
  for (int v = 0; v < kSkinVertices; ++v) {
    double strain = 0;
    for (int u : neighbours_[v]) {
      const Eigen::Vector3d e = neutral_.row(u) - neutral_.row(v);
      strain += (D.row(u) - D.row(v)).dot(e.transpose()) / e.squaredNorm();
    }
    if (!neighbours_[v].empty()) strain /= double(neighbours_[v].size());
    const double compression = std::max(0.0, -strain);
    bulge.row(v) = 1.2 * std::tanh(compression / 0.15) * skin_normals_.row(v);
  }
  D += bulge;
  for (int v = 0; v < kSkinVertices; ++v) {
    if (skull_weight_[v] <= 0) continue;
    const Eigen::RowVector3d nv = skin_normals_.row(v);
    D.row(v) -= 0.8 * skull_weight_[v] * D.row(v).dot(nv) * nv;
  }
  Eigen::MatrixX3d V = neutral_ + D;
  // Eyeballs.
  for (int s = 0; s < 2; ++s) {
    const Eigen::Matrix3d R = EyeRotation(s == 0 ? state.eye_left : state.eye_right);
    for (int v = kEyeBegin[s]; v <= kEyeEnd[s]; ++v)
      V.row(v) = (R * (V.row(v).transpose() - eye_centre_[s]) + eye_centre_[s]).transpose();
  }
  // Jaw: screw interpolation of the rigid jaw motion by each vertex's weight (the rotation angle
  // and the translation scaled together), then the sculpted jawOpen detail.
  const Rigid3d J = JawTransform(state.jaw);
  const Eigen::AngleAxisd aa(J.rotation);
  const Eigen::Vector3d t_at_hinge = J * hinge_point_ - hinge_point_;
  for (int v = 0; v < n; ++v) {
    const double w = jaw_weight_[v];
    if (w <= 0 && jaw_detail_.row(v).squaredNorm() == 0) continue;
    const Eigen::Matrix3d Rw = Eigen::AngleAxisd(w * aa.angle(), aa.axis()).toRotationMatrix();
    const Eigen::Vector3d x = V.row(v).transpose();
    V.row(v) = (Rw * (x - hinge_point_) + hinge_point_ + w * t_at_hinge).transpose() +
               std::max(0.0, state.jaw[0]) * jaw_detail_.row(v);
  }
  // Lip contact: the lower lip does not rise through the upper.
  for (int pass = 0; pass < 10; ++pass)
    for (const auto& [u, l] : lip_pairs_) {
      const double overlap = V(l, 1) - V(u, 1);
      if (overlap > 0) {
        V(u, 1) += 0.5 * overlap;
        V(l, 1) -= 0.5 * overlap;
      }
    }
  return V;
}

// ---------------------------------------------------------------------------------------------
// Clips.

namespace {

struct Mix {
  const char* name;
  std::vector<std::pair<const char*, double>> shapes;
  double jaw = 0.0;
};

// Emotions as named mixes (both sides).
const std::vector<Mix>& Emotions() {
  static const std::vector<Mix> m = {
      {"joy", {{"mouthSmile", 0.9}, {"cheekSquint", 0.6}, {"eyeSquint", 0.4}}, 0.05},
      {"sadness", {{"mouthFrown", 0.7}, {"browInnerUp", 0.8}, {"mouthShrugLower", 0.4}}, 0.0},
      {"surprise", {{"browInnerUp", 0.9}, {"browOuterUp", 0.9}, {"eyeWide", 0.8}}, 0.25},
      {"anger", {{"browDown", 0.9}, {"noseSneer", 0.5}, {"mouthPress", 0.6}}, 0.0},
      {"disgust", {{"noseSneer", 0.9}, {"mouthUpperUp", 0.7}, {"browDown", 0.4}}, 0.03},
      {"fear", {{"browInnerUp", 0.8}, {"eyeWide", 0.7}, {"mouthStretch", 0.6}}, 0.1},
      {"contempt", {{"mouthDimple_L", 0.7}, {"mouthSmile_L", 0.4}}, 0.0},
  };
  return m;
}

void AddShape(const IctWorld& w, IctState* s, const std::string& base, double a) {
  const int k = w.Expression(base);
  if (k >= 0) {
    s->activation[k] += a;
    return;
  }
  for (const char* side : {"_L", "_R"}) {
    const int ks = w.Expression(base + side);
    if (ks >= 0) s->activation[ks] += a;
  }
}

// A smooth envelope 0 → 1 → 0 over [0, 1].
double Envelope(double t) { return std::sin(M_PI * std::clamp(t, 0.0, 1.0)); }

// Saccades and blinks over a clip, in place.
void AddGaze(const IctWorld& w, Random& rng, std::vector<IctState>* frames, double amplitude) {
  Eigen::Vector2d gaze = Eigen::Vector2d::Zero(), target = gaze;
  int hold = 0, blink = -1000;
  const int bl = w.Expression("eyeBlink_L"), br = w.Expression("eyeBlink_R");
  for (size_t f = 0; f < frames->size(); ++f) {
    if (--hold <= 0) {
      target = Eigen::Vector2d(rng.Uniform(-amplitude, amplitude), rng.Uniform(-0.6 * amplitude, 0.6 * amplitude));
      hold = 20 + rng.UniformInt(60);
    }
    gaze += 0.35 * (target - gaze);
    (*frames)[f].eye_left = gaze;
    (*frames)[f].eye_right = gaze;
    if (rng.Bernoulli(0.012)) blink = int(f);
    const double b = Envelope((int(f) - blink) / 9.0);
    if (bl >= 0) (*frames)[f].activation[bl] = std::max((*frames)[f].activation[bl], b);
    if (br >= 0) (*frames)[f].activation[br] = std::max((*frames)[f].activation[br], b);
  }
}

std::vector<IctState> RomClip(const IctWorld& w, int frames_per_shape) {
  std::vector<IctState> out;
  for (int k = 0; k < int(w.expression_names().size()); ++k) {
    if (w.IsRigDriven(k)) continue;
    for (int f = 0; f < frames_per_shape; ++f) {
      IctState s = w.Neutral();
      s.activation[k] = Envelope(f / double(frames_per_shape - 1));
      out.push_back(s);
    }
  }
  // Jaw and gaze sweeps.
  const int sweep = 3 * frames_per_shape;
  for (int f = 0; f < sweep; ++f) {
    const double e = Envelope(f / double(sweep - 1));
    IctState s = w.Neutral();
    s.jaw[0] = 0.55 * e;
    out.push_back(s);
  }
  for (int f = 0; f < sweep; ++f) {
    IctState s = w.Neutral();
    s.jaw[1] = 0.12 * std::sin(2 * M_PI * f / (sweep - 1));
    s.jaw[0] = 0.08;
    out.push_back(s);
  }
  for (int f = 0; f < sweep; ++f) {
    IctState s = w.Neutral();
    s.jaw[2] = 3.0 * Envelope(f / double(sweep - 1));
    out.push_back(s);
  }
  for (int f = 0; f < sweep; ++f) {
    IctState s = w.Neutral();
    const double a = 2 * M_PI * f / (sweep - 1);
    s.eye_left = s.eye_right = Eigen::Vector2d(0.4 * std::cos(a), 0.3 * std::sin(a));
    out.push_back(s);
  }
  return out;
}

std::vector<IctState> SpeechClip(const IctWorld& w, int frames, Random& rng) {
  static const char* kVisemes[] = {"mouthFunnel", "mouthPucker", "mouthStretch", "mouthRollLower", "mouthUpperUp",
                                   "mouthLowerDown", "mouthClose", "mouthPress", "mouthShrugUpper", "mouthSmile"};
  std::vector<IctState> out(frames, w.Neutral());
  const double rate = rng.Uniform(3.0, 5.0);  // syllables per second at 60 fps
  int f0 = 0;
  while (f0 < frames) {
    const int len = std::max(6, int(60.0 / rate * rng.Uniform(0.7, 1.3)));
    const double open = rng.Uniform(0.04, 0.3);
    const char* viseme = kVisemes[rng.UniformInt(10)];
    const double a = rng.Uniform(0.3, 0.9);
    for (int f = f0; f < std::min(frames, f0 + len); ++f) {
      const double e = Envelope((f - f0) / double(len));
      out[f].jaw[0] = open * e;
      AddShape(w, &out[f], viseme, a * e);
    }
    f0 += len;
  }
  return out;
}

std::vector<IctState> EmotionClip(const IctWorld& w, int frames, const Mix& mix, Random& rng) {
  std::vector<IctState> out(frames, w.Neutral());
  const double peak = rng.Uniform(0.6, 1.0);
  for (int f = 0; f < frames; ++f) {
    const double e = Smoothstep(f / (0.3 * frames)) * Smoothstep((frames - 1 - f) / (0.3 * frames));
    for (const auto& [name, a] : mix.shapes) AddShape(w, &out[f], name, peak * a * e);
    out[f].jaw[0] = peak * mix.jaw * e;
  }
  return out;
}

}  // namespace

std::vector<IctClip> GenerateIctDataset(const IctWorld& world, int total_frames, uint64_t seed) {
  Random rng(seed);
  std::vector<IctClip> clips;
  // Range of motion: each free shape alone, jaw and gaze sweeps (about a third of the frames).
  const int free_shapes = [&] {
    int c = 0;
    for (int k = 0; k < int(world.expression_names().size()); ++k) c += !world.IsRigDriven(k);
    return c;
  }();
  const int per_shape = std::clamp(total_frames / 3 / (free_shapes + 12), 8, 40);
  clips.push_back({"rom_00", "rom", RomClip(world, per_shape)});
  int used = int(clips.back().frames.size());
  const int clip_len = std::clamp(total_frames / 40, 60, 240);
  for (int c = 0; used < total_frames; ++c) {
    IctClip clip;
    if (c % 2 == 0) {
      clip.kind = "speech";
      clip.name = "speech_" + std::to_string(c / 2);
      clip.frames = SpeechClip(world, clip_len, rng);
    } else {
      const Mix& mix = Emotions()[(c / 2) % Emotions().size()];
      clip.kind = "emotion";
      clip.name = std::string(mix.name) + "_" + std::to_string(c / 2);
      clip.frames = EmotionClip(world, clip_len, mix, rng);
    }
    AddGaze(world, rng, &clip.frames, 0.3);
    const int keep = std::min(int(clip.frames.size()), total_frames - used);
    if (keep < 12) break;
    clip.frames.resize(keep);
    used += keep;
    clips.push_back(std::move(clip));
  }
  return clips;
}

std::vector<IctState> GenerateIctPerformance(const IctWorld& world, int frames, uint64_t seed) {
  Random rng(seed);
  // Speech over the whole shot, faster than the dataset's, under random mixes of 4-7 free shapes
  // that no dataset clip combines (any shapes, not the named emotions), each rising and falling
  // on its own timing.
  std::vector<IctState> out = SpeechClip(world, frames, rng);
  std::vector<int> free;
  for (int k = 0; k < int(world.expression_names().size()); ++k)
    if (!world.IsRigDriven(k) && world.expression_names()[k].rfind("eyeBlink", 0) != 0) free.push_back(k);
  int f0 = 0;
  while (f0 < frames) {
    const int len = 40 + rng.UniformInt(80);
    const int count = 4 + rng.UniformInt(4);
    for (int i = 0; i < count; ++i) {
      const int k = free[rng.UniformInt(int(free.size()))];
      const double a = rng.Uniform(0.3, 1.0);
      const int start = f0 + rng.UniformInt(len / 2), dur = len / 2 + rng.UniformInt(len / 2);
      for (int f = start; f < std::min(frames, start + dur); ++f)
        out[f].activation[k] += a * Envelope((f - start) / double(dur));
    }
    f0 += len;
  }
  for (IctState& s : out) {
    s.jaw[0] *= 1.3;
    s.jaw[1] = 0.0;
  }
  AddGaze(world, rng, &out, 0.4);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Delivery.

namespace {

void WriteObjCm(const std::string& path, const Eigen::MatrixX3d& V_mm, const FaceMatrix& F) {
  std::ostringstream s;
  s.precision(9);
  for (int v = 0; v < V_mm.rows(); ++v)
    s << "v " << V_mm(v, 0) / 10.0 << " " << V_mm(v, 1) / 10.0 << " " << V_mm(v, 2) / 10.0 << "\n";
  for (int f = 0; f < F.rows(); ++f) s << "f " << F(f, 0) + 1 << " " << F(f, 1) + 1 << " " << F(f, 2) + 1 << "\n";
  WriteFileAtomic(path, s.str());
}

Json WorldJson(const IctWorldOptions& o) {
  Json j = MakeJsonDocument("sinew.ict_world", 1);
  j["ict_dir"] = o.ict_dir;
  j["person_seed"] = o.person_seed;
  j["identity_modes"] = o.identity_modes;
  j["identity_range"] = o.identity_range;
  return j;
}

IctWorldOptions ReadWorldJson(const std::string& path) {
  const Json j = ReadJsonFormat(path, "sinew.ict_world", 1);
  const JsonReader r(j, path);
  IctWorldOptions o;
  o.ict_dir = r.String("ict_dir");
  o.person_seed = j["person_seed"].get<uint64_t>();
  o.identity_modes = r.Int("identity_modes");
  o.identity_range = r.Double("identity_range");
  return o;
}

Json PoseJson(const IctWorld& w, const IctState& s) {
  const Rigid3d J = w.JawTransform(s.jaw);
  Json m = Json::array();
  for (int i = 0; i < 3; ++i)
    m.push_back({J.rotation(i, 0), J.rotation(i, 1), J.rotation(i, 2), J.translation[i] / 10.0});
  m.push_back({0, 0, 0, 1});
  Json f = {{"jaw_matrix", m}};
  for (int e = 0; e < 2; ++e) {
    const Eigen::Matrix3d R = w.EyeRotation(e == 0 ? s.eye_left : s.eye_right);
    Json rm = Json::array();
    for (int i = 0; i < 3; ++i) rm.push_back({R(i, 0), R(i, 1), R(i, 2)});
    f[e == 0 ? "eye_left_rotation" : "eye_right_rotation"] = rm;
  }
  return f;
}

}  // namespace

IctWorldOptions ReadIctWorld(const std::string& world_dir) { return ReadWorldJson(JoinPath(world_dir, "world.json")); }

void IctActorOptions::Check() const {
  world.Check();
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (frames < 100 || frames > 100000) SINEW_THROW_INPUT() << "--frames: expected 100..100000, got " << frames;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

void RunIctActor(const IctActorOptions& o) {
  o.Check();
  const IctWorld world(o.world);
  StagedDirectory out(o.out_dir);
  const std::string delivery = JoinPath(out.path(), "delivery");
  MakeDirectories(JoinPath(delivery, "clips"));
  WriteObjCm(JoinPath(delivery, "head.obj"), world.neutral_mesh().vertices, world.neutral_mesh().faces);
  IctState open = world.Neutral();
  open.jaw[0] = world.reference_open_rad();
  WriteObjCm(JoinPath(delivery, "jaw_open.obj"), world.Evaluate(open), world.neutral_mesh().faces);
  Json parts = MakeJsonDocument("sinew.head_parts", 1);
  parts["parts"] = {{"skin", {{0, 14061}}},
                    {"gums", {{kGumsBegin, kGumsEnd}}},
                    {"teeth_upper", {{17039, 19246}}},
                    {"teeth_lower", {{kLowerTeethBegin, kLowerTeethEnd}}},
                    {"eye_left", {{"sclera", {{21451, 22220}}}, {"iris", {{22221, 23020}}}}},
                    {"eye_right", {{"sclera", {{23021, 23790}}}, {"iris", {{23791, 24590}}}}},
                    {"ignore", {{24591, world.num_vertices() - 1}}}};
  WriteJson(JoinPath(delivery, "head_parts.json"), parts);
  const Json indices = ReadJson(JoinPath(o.world.ict_dir, "vertex_indices.json"));
  Json landmarks = MakeJsonDocument("sinew.landmarks", 1);
  Json list = Json::array();
  const std::vector<int> ids = indices["idx_to_landmark_verts"].get<std::vector<int>>();
  for (int k = 0; k < 68; ++k) list.push_back({{"index", k}, {"vertex", ids[k]}});
  landmarks["landmarks"] = list;
  WriteJson(JoinPath(delivery, "landmarks.json"), landmarks);

  const std::vector<IctClip> clips = GenerateIctDataset(world, o.frames, o.seed);
  long total = 0;
  for (const IctClip& c : clips) total += long(c.frames.size());
  Progress progress("ict world dataset", total, "frames");
  Json poses = MakeJsonDocument("sinew.pose_import", 1);
  poses["units"] = "cm";
  poses["fps"] = 60.0;
  Json pose_clips = Json::array();
  for (const IctClip& c : clips) {
    ClipMeshes meshes;
    meshes.num_frames = int(c.frames.size());
    meshes.num_vertices = IctWorld::kSkinVertices;
    meshes.data.resize(size_t(meshes.num_frames) * meshes.num_vertices * 3);
    ParallelFor(0, meshes.num_frames, o.threads, [&](int f) {
      meshes.SetFrame(f, world.Evaluate(c.frames[f]).topRows(IctWorld::kSkinVertices));
      progress.Advance();
    });
    const std::string dir = JoinPath(JoinPath(delivery, "clips"), c.name);
    MakeDirectories(dir);
    WriteClipMeshes(JoinPath(dir, "meshes.npy"), meshes);
    Json frames = Json::array();
    for (const IctState& s : c.frames) frames.push_back(PoseJson(world, s));
    pose_clips.push_back({{"name", c.name}, {"kind", c.kind}, {"fps", 60.0}, {"frames", frames}});
  }
  progress.Finish();
  poses["clips"] = pose_clips;
  WriteJson(JoinPath(delivery, "poses.json"), poses);
  WriteJson(JoinPath(out.path(), "world.json"), WorldJson(o.world));
  out.Commit();
}

void IctShotOptions::Check() const {
  if (world_dir.empty() || !FileExists(JoinPath(world_dir, "world.json"))) {
    SINEW_THROW_INPUT() << "--world: '" << world_dir << "' is not an ICT world (no world.json; run sinew synth actor "
                        << "--face ict)";
  }
  if (markers_path.empty()) SINEW_THROW_INPUT() << "--markers: the imported actor's markers.json is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (frames < 2) SINEW_THROW_INPUT() << "--frames: expected >= 2, got " << frames;
  if (!(noise_mm >= 0)) SINEW_THROW_INPUT() << "--noise-mm: expected >= 0, got " << noise_mm;
  for (double p : {dropout, outliers, swaps})
    if (!(p >= 0 && p < 1)) SINEW_THROW_INPUT() << "--dropout/--outliers/--swaps: expected in [0, 1), got " << p;
}

void RunIctShot(const IctShotOptions& o) {
  o.Check();
  const IctWorld world(ReadWorldJson(JoinPath(o.world_dir, "world.json")));
  const TriMesh skin = SubMesh(world.neutral_mesh(), [] {
    std::vector<int> ids(IctWorld::kSkinVertices);
    for (int v = 0; v < IctWorld::kSkinVertices; ++v) ids[v] = v;
    return ids;
  }());
  const MarkerLayout layout = ReadMarkerLayout(o.markers_path, int(skin.faces.rows()));
  const std::vector<IctState> states = GenerateIctPerformance(world, o.frames, o.seed);
  StagedDirectory out(o.out_dir);
  MakeDirectories(JoinPath(out.path(), "truth"));
  MakeDirectories(JoinPath(out.path(), "delivery"));
  ClipMeshes truth;
  truth.num_frames = o.frames;
  truth.num_vertices = IctWorld::kSkinVertices;
  truth.data.resize(size_t(o.frames) * truth.num_vertices * 3);
  std::vector<Eigen::MatrixX3d> marker_truth(o.frames);
  Progress progress("ict world shot", o.frames, "frames");
  ParallelFor(0, o.frames, o.threads, [&](int f) {
    const Eigen::MatrixX3d V = world.Evaluate(states[f]).topRows(IctWorld::kSkinVertices);
    truth.SetFrame(f, V);
    marker_truth[f] = layout.Evaluate(V, skin.faces);
    progress.Advance();
  });
  progress.Finish();
  WriteClipMeshes(JoinPath(out.path(), "truth/meshes.npy"), truth);
  // Truth poses about the hinge, in the world's own terms (the solve's puppet has its own pivot).
  PoseTrack poses;
  poses.fps = 60.0;
  for (const IctState& s : states) {
    FramePose p;
    const Rigid3d J = world.JawTransform(s.jaw);
    const Eigen::Vector3d c = world.hinge_point();
    p.jaw_transform << RotationToAxisAngle(J.rotation), J * c - c;
    p.jaw_controls = s.jaw;
    p.eye_left = s.eye_left;
    p.eye_right = s.eye_right;
    poses.frames.push_back(p);
  }
  WritePoses(JoinPath(out.path(), "truth/poses.json"), poses);
  // Observed markers: noise, bursts of dropouts, outliers, label swaps between neighbours.
  Random rng(o.seed * 7919 + 1);
  const int M = layout.size();
  Tracks3d tracks;
  std::vector<std::string> labels;
  for (const MarkerDefinition& m : layout.markers) labels.push_back("ICT_" + m.name);
  tracks.fps = 60.0;
  tracks.Resize(o.frames, labels);
  std::vector<int> dropped_until(M, -1);
  for (int f = 0; f < o.frames; ++f)
    for (int m = 0; m < M; ++m) {
      if (f <= dropped_until[m]) continue;
      if (o.dropout > 0 && rng.Bernoulli(o.dropout / 6.0)) {
        dropped_until[m] = f + 5;  // bursts of 6 frames
        continue;
      }
      Eigen::Vector3d p = marker_truth[f].row(m).transpose();
      if (o.swaps > 0 && rng.Bernoulli(o.swaps)) {
        int best = -1;
        double best_d = 1e300;
        for (int k = 0; k < M; ++k) {
          const double d = (marker_truth[f].row(k) - marker_truth[f].row(m)).norm();
          if (k != m && d < best_d) {
            best_d = d;
            best = k;
          }
        }
        p = marker_truth[f].row(best).transpose();
      }
      p += o.noise_mm * Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
      if (o.outliers > 0 && rng.Bernoulli(o.outliers)) {
        const Eigen::Vector3d d(rng.Normal(), rng.Normal(), rng.Normal());
        p += rng.Uniform(3.0, 10.0) * d.normalized();
      }
      tracks.Set(f, m, p, 0.0);
    }
  C3dWriteOptions c3d;
  c3d.units = "cm";
  WriteC3d(JoinPath(out.path(), "delivery/markers.c3d"), tracks, c3d);
  Json map = MakeJsonDocument("sinew.marker_name_map", 1);
  Json entries = Json::object();
  for (int m = 0; m < M; ++m) entries[labels[m]] = layout.markers[m].name;
  map["map"] = entries;
  WriteJson(JoinPath(out.path(), "delivery/name_map.json"), map);
  out.Commit();
}

}  // namespace sinew::synth
