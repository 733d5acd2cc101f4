#include "model/template_transfer.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include "core/error.h"

namespace sinew {

void TemplateTransferOptions::Check() const {
  if (!(rbf_smoothing_mm >= 0 && std::isfinite(rbf_smoothing_mm))) {
    SINEW_THROW_INPUT() << "rbf_smoothing_mm: expected >= 0, got " << rbf_smoothing_mm;
  }
  if (!(mouth_side_radius_mm >= 0 && std::isfinite(mouth_side_radius_mm))) {
    SINEW_THROW_INPUT() << "mouth_side_radius_mm: expected >= 0, got " << mouth_side_radius_mm;
  }
  if (!(eye_side_radius_mm >= 0 && std::isfinite(eye_side_radius_mm))) {
    SINEW_THROW_INPUT() << "eye_side_radius_mm: expected >= 0, got " << eye_side_radius_mm;
  }
}

// ---------------------------------------------------------------------------------------------
// RBF warp.

LandmarkWarp LandmarkWarp::Fit(const Eigen::MatrixX3d& from, const Eigen::MatrixX3d& to, double smoothing_mm) {
  SINEW_CHECK(from.rows() == to.rows());
  const int L = int(from.rows());
  if (L < 4) SINEW_THROW_INPUT() << "landmark warp: needs at least 4 landmarks, got " << L;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(L + 4, L + 4);
  for (int i = 0; i < L; ++i) {
    for (int j = 0; j < L; ++j) A(i, j) = (from.row(i) - from.row(j)).norm();
    A(i, i) += smoothing_mm;
    A(i, L) = 1.0;
    A.block<1, 3>(i, L + 1) = from.row(i);
    A(L, i) = 1.0;
    A.block<3, 1>(L + 1, i) = from.row(i).transpose();
  }
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(L + 4, 3);
  rhs.topRows(L) = to;
  // Affine part needs non-coplanar landmarks.
  const Eigen::RowVector3d mean = from.colwise().mean();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd((from.rowwise() - mean), Eigen::ComputeThinU);
  const Eigen::Vector3d sv = svd.singularValues();
  if (!(sv[2] > 1e-6 * sv[0])) {
    SINEW_THROW_INPUT() << "landmark warp: the landmarks are coplanar or collinear";
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(A);
  if (!lu.isInvertible()) SINEW_THROW_INPUT() << "landmark warp: degenerate landmarks (two coincide?)";
  const Eigen::MatrixXd x = lu.solve(rhs);
  LandmarkWarp w;
  w.centres_ = from;
  w.weights_ = x.topRows(L);
  w.offset_ = x.row(L).transpose();
  w.linear_ = x.bottomRows(3).transpose();
  return w;
}

Eigen::Vector3d LandmarkWarp::Apply(const Eigen::Vector3d& x) const {
  Eigen::Vector3d y = linear_ * x + offset_;
  for (int i = 0; i < centres_.rows(); ++i) {
    y += (x - centres_.row(i).transpose()).norm() * weights_.row(i).transpose();
  }
  return y;
}

Eigen::MatrixX3d LandmarkWarp::Apply(const Eigen::MatrixX3d& points) const {
  Eigen::MatrixX3d out(points.rows(), 3);
  for (int i = 0; i < points.rows(); ++i) out.row(i) = Apply(Eigen::Vector3d(points.row(i).transpose())).transpose();
  return out;
}

// ---------------------------------------------------------------------------------------------
// Closest points.

Eigen::Vector3d ClosestPointBarycentric(const Eigen::Vector3d& p,
                                        const Eigen::Vector3d& a,
                                        const Eigen::Vector3d& b,
                                        const Eigen::Vector3d& c) {
  // Ericson, Real-Time Collision Detection §5.1.5.
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) return {1, 0, 0};  // degenerate triangle
  const double v = vb / denom, w = vc / denom;
  return {1 - v - w, v, w};
}

ClosestPointQuery::ClosestPointQuery(const Eigen::MatrixX3d& V, const FaceMatrix& F) : V_(V), F_(F) {
  SINEW_CHECK(F.rows() > 0);
  const Eigen::Vector3d lo = V.colwise().minCoeff().transpose(), hi = V.colwise().maxCoeff().transpose();
  double edge = 0;
  for (int f = 0; f < F.rows(); ++f) edge += (V.row(F(f, 0)) - V.row(F(f, 1))).norm();
  edge /= F.rows();
  const Eigen::Vector3d extent = (hi - lo).cwiseMax(1e-9);
  // About two triangles' width per cell, but never more than ~2^21 cells.
  cell_ = std::max(2.0 * edge, 1e-9);
  while ((extent / cell_).array().ceil().prod() > 2e6) cell_ *= 1.5;
  origin_ = lo;
  for (int k = 0; k < 3; ++k) dims_[k] = std::max(1, int(std::ceil(extent[k] / cell_)));
  cells_.assign(size_t(dims_.prod()), {});
  for (int f = 0; f < F.rows(); ++f) {
    Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = a;
    for (int k = 1; k < 3; ++k) {
      a = a.cwiseMin(V.row(F(f, k)).transpose());
      b = b.cwiseMax(V.row(F(f, k)).transpose());
    }
    Eigen::Vector3i i0, i1;
    for (int k = 0; k < 3; ++k) {
      i0[k] = std::clamp(int(std::floor((a[k] - origin_[k]) / cell_)), 0, dims_[k] - 1);
      i1[k] = std::clamp(int(std::floor((b[k] - origin_[k]) / cell_)), 0, dims_[k] - 1);
    }
    for (int z = i0.z(); z <= i1.z(); ++z)
      for (int y = i0.y(); y <= i1.y(); ++y)
        for (int x = i0.x(); x <= i1.x(); ++x) cells_[(size_t(z) * dims_.y() + y) * dims_.x() + x].push_back(f);
  }
}

bool ClosestPointQuery::Closest(const Eigen::Vector3d& p,
                                SurfacePoint* point,
                                double* distance_mm,
                                const std::function<bool(int)>& accept) const {
  Eigen::Vector3i c;
  for (int k = 0; k < 3; ++k) c[k] = int(std::floor((p[k] - origin_[k]) / cell_));
  // Rings beyond this index distance lie wholly outside the grid.
  int max_ring = 0;
  for (int k = 0; k < 3; ++k) max_ring = std::max({max_ring, std::abs(c[k]), std::abs(c[k] - (dims_[k] - 1))});
  double best = std::numeric_limits<double>::infinity();
  int best_f = -1;
  Eigen::Vector3d best_b(1, 0, 0);
  auto visit = [&](int x, int y, int z) {
    if (x < 0 || y < 0 || z < 0 || x >= dims_.x() || y >= dims_.y() || z >= dims_.z()) return;
    for (int f : cells_[(size_t(z) * dims_.y() + y) * dims_.x() + x]) {
      if (accept && !accept(f)) continue;
      const Eigen::Vector3d a = V_.row(F_(f, 0)), b = V_.row(F_(f, 1)), cc = V_.row(F_(f, 2));
      const Eigen::Vector3d bc = ClosestPointBarycentric(p, a, b, cc);
      const double d = (bc[0] * a + bc[1] * b + bc[2] * cc - p).norm();
      if (d < best || (d == best && f < best_f)) {
        best = d;
        best_f = f;
        best_b = bc;
      }
    }
  };
  for (int r = 0; r <= max_ring; ++r) {
    for (int z = c.z() - r; z <= c.z() + r; ++z)
      for (int y = c.y() - r; y <= c.y() + r; ++y) {
        const bool face = std::abs(z - c.z()) == r || std::abs(y - c.y()) == r;
        if (face) {
          for (int x = c.x() - r; x <= c.x() + r; ++x) visit(x, y, z);
        } else {
          visit(c.x() - r, y, z);
          if (r > 0) visit(c.x() + r, y, z);
        }
      }
    // Unvisited cells are at least r cells away.
    if (best_f >= 0 && best <= r * cell_) break;
  }
  if (best_f < 0) return false;
  point->triangle = best_f;
  point->barycentric = best_b;
  point->depth_mm = 0.0;
  *distance_mm = best;
  return true;
}

// ---------------------------------------------------------------------------------------------
// Landmarks and the mouth side.

double LandmarkFaceSize(const Eigen::MatrixX3d& P) {
  const Eigen::RowVector3d mean = P.colwise().mean();
  return std::sqrt((P.rowwise() - mean).rowwise().squaredNorm().mean());
}

Eigen::MatrixX3d LandmarkPositions(const TriMesh& mesh, const std::vector<int>& ids) {
  Eigen::MatrixX3d P(ids.size(), 3);
  for (size_t i = 0; i < ids.size(); ++i) P.row(i) = mesh.vertices.row(ids[i]);
  return P;
}

namespace {

Eigen::VectorXd GraphDistance(const TriMesh& mesh, const std::vector<int>& sources) {
  const int n = int(mesh.vertices.rows());
  std::vector<std::vector<std::pair<int, double>>> adj(n);
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      const double d = (mesh.vertices.row(a) - mesh.vertices.row(b)).norm();
      adj[a].emplace_back(b, d);
      adj[b].emplace_back(a, d);
    }
  }
  Eigen::VectorXd dist = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (int s : sources) {
    dist[s] = 0;
    queue.emplace(0.0, s);
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (const auto& [w, len] : adj[v]) {
      if (d + len < dist[w]) {
        dist[w] = d + len;
        queue.emplace(dist[w], w);
      }
    }
  }
  return dist;
}

// The intersection of the line y + t n closest to y (|t| <= max_t) with the accepted triangles of
// `mesh` (Möller–Trumbore, brute force: the embedded points are a few thousand).
bool RayCast(const TriMesh& mesh, const Eigen::Vector3d& y, const Eigen::Vector3d& n, double max_t,
             const std::function<bool(int)>& accept, SurfacePoint* point, double* distance_mm) {
  double best = max_t;
  int best_f = -1;
  Eigen::Vector3d best_b;
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)),
                          c = mesh.vertices.row(mesh.faces(f, 2));
    // Cheap reject: the triangle's bounding sphere must come within reach of the segment.
    const Eigen::Vector3d centre = (a + b + c) / 3.0;
    const double radius = std::max({(a - centre).norm(), (b - centre).norm(), (c - centre).norm()});
    if ((centre - y).norm() > max_t + radius) continue;
    const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = n.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d tv = y - a;
    const double u = tv.dot(pv) / det;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = n.dot(qv) / det;
    if (v < 0 || u + v > 1) continue;
    const double t = e2.dot(qv) / det;
    if (std::abs(t) >= best || !accept(f)) continue;
    best = std::abs(t);
    best_f = f;
    best_b = Eigen::Vector3d(1 - u - v, u, v);
  }
  if (best_f < 0) return false;
  point->triangle = best_f;
  point->barycentric = best_b;
  point->depth_mm = 0.0;
  *distance_mm = best;
  return true;
}

}  // namespace

Eigen::VectorXd OpeningSideField(const TriMesh& mesh,
                                 const std::vector<int>& landmarks,
                                 FaceOpening opening,
                                 Eigen::VectorXd* near) {
  SINEW_CHECK(landmarks.size() == 68);
  const std::vector<int>& L = landmarks;
  std::vector<int> upper, lower;
  switch (opening) {
    case FaceOpening::kMouth: upper = {L[61], L[62], L[63]}; lower = {L[65], L[66], L[67]}; break;
    case FaceOpening::kEyeRight: upper = {L[37], L[38]}; lower = {L[40], L[41]}; break;
    case FaceOpening::kEyeLeft: upper = {L[43], L[44]}; lower = {L[46], L[47]}; break;
  }
  const Eigen::VectorXd du = GraphDistance(mesh, upper), dl = GraphDistance(mesh, lower);
  if (near) *near = du.cwiseMin(dl);
  Eigen::VectorXd s = du - dl;
  for (int v = 0; v < s.size(); ++v) {
    if (!std::isfinite(s[v])) s[v] = 0.0;  // unreachable (another component): no side
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Transfer.

TemplateTransferResult TransferTemplate(const Actor& tmpl,
                                        const TriMesh& target,
                                        const std::vector<int>& target_landmarks,
                                        const TemplateTransferOptions& options) {
  options.Check();
  SINEW_CHECK(tmpl.landmarks.size() == 68);
  if (target_landmarks.size() != 68) {
    SINEW_THROW_INPUT() << "template transfer: expected 68 landmarks, got " << target_landmarks.size();
  }
  const TriMesh& src = tmpl.neutral;
  const Eigen::MatrixX3d from = LandmarkPositions(src, tmpl.landmarks);
  const Eigen::MatrixX3d to = LandmarkPositions(target, target_landmarks);
  const LandmarkWarp warp = LandmarkWarp::Fit(from, to, options.rbf_smoothing_mm);
  TemplateTransferResult result;
  result.scale = LandmarkFaceSize(to) / LandmarkFaceSize(from);

  // Sides of the mouth slit and the eye openings on both faces.
  constexpr int kOpenings = 3;
  Eigen::VectorXd src_side[kOpenings], src_near[kOpenings];
  std::vector<int> dst_face_side[kOpenings];
  for (int o = 0; o < kOpenings; ++o) {
    src_side[o] = OpeningSideField(src, tmpl.landmarks, FaceOpening(o), &src_near[o]);
    const Eigen::VectorXd dst_side = OpeningSideField(target, target_landmarks, FaceOpening(o));
    dst_face_side[o].assign(target.faces.rows(), 0);
    for (int f = 0; f < target.faces.rows(); ++f) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += dst_side[target.faces(f, k)];
      dst_face_side[o][f] = s > 0 ? 1 : s < 0 ? -1 : 0;
    }
  }
  const double radius[kOpenings] = {options.mouth_side_radius_mm, options.eye_side_radius_mm,
                                    options.eye_side_radius_mm};

  const Eigen::MatrixX3d src_normals = VertexNormals(src.vertices, src.faces);
  const ClosestPointQuery query(target.vertices, target.faces);
  // Normals of the warped template and of the new face: a point may only land on skin that faces
  // the same way (cos > min_normal_cos), so an upper-lip point does not jump under a larger nose.
  const Eigen::MatrixX3d warped = warp.Apply(src.vertices);
  const Eigen::MatrixX3d warped_normals = VertexNormals(warped, src.faces);
  const Eigen::MatrixX3d dst_face_normals = FaceNormals(target.vertices, target.faces);
  constexpr double kMinNormalCos = 0.3;
  // Rays longer than this (mm, scaled by face size) fall back to the closest point.
  const double max_ray_mm = 8.0 * result.scale;
  double sum = 0;
  long count = 0;
  auto transfer = [&](const SurfacePoint& sp) {
    SurfacePoint on_skin = sp;
    on_skin.depth_mm = 0.0;
    const Eigen::Vector3d x = EvaluateSurfacePoint(on_skin, src.vertices, src.faces, src_normals);
    // The nearest opening within its radius decides the side the point must keep.
    int opening = -1, want = 0;
    double best_near = std::numeric_limits<double>::infinity();
    for (int o = 0; o < kOpenings; ++o) {
      double side = 0, near = 0;
      for (int k = 0; k < 3; ++k) {
        side += sp.barycentric[k] * src_side[o][src.faces(sp.triangle, k)];
        near += sp.barycentric[k] * src_near[o][src.faces(sp.triangle, k)];
      }
      if (near < radius[o] && near < best_near && side != 0) {
        best_near = near;
        opening = o;
        want = side > 0 ? 1 : -1;
      }
    }
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) n += sp.barycentric[k] * warped_normals.row(src.faces(sp.triangle, k)).transpose();
    n.normalize();
    auto facing = [&](int f) { return dst_face_normals.row(f).dot(n) > kMinNormalCos; };
    SurfacePoint out;
    double d = 0;
    bool ok = false;
    const Eigen::Vector3d y = warp.Apply(x);
    auto side_ok = [&](int f) { return opening < 0 || dst_face_side[opening][f] == want; };
    if (opening >= 0) ++result.side_constrained;
    // First along the warped template normal (the point keeps its place across the skin where
    // the new face bulges or steepens, e.g. a larger nose base above the upper lip), then the
    // closest point.
    ok = RayCast(target, y, n, max_ray_mm, [&](int f) { return side_ok(f) && facing(f); }, &out, &d);
    if (!ok && opening >= 0) {
      ok = query.Closest(y, &out, &d, [&](int f) { return side_ok(f) && facing(f); });
    }
    if (!ok) ok = query.Closest(y, &out, &d, facing);
    if (!ok) SINEW_CHECK(query.Closest(y, &out, &d));
    out.depth_mm = sp.depth_mm;
    sum += d;
    ++count;
    result.max_projection_mm = std::max(result.max_projection_mm, d);
    return out;
  };

  result.muscles = tmpl.muscles;
  for (MuscleCurve& c : result.muscles.curves) {
    for (SurfacePoint& p : c.points) p = transfer(p);
  }
  result.markers = tmpl.markers;
  for (MarkerDefinition& m : result.markers.markers) m.surface = transfer(m.surface);
  result.mean_projection_mm = count ? sum / count : 0.0;

  // Face mask: the mask indicator of the closest warped-template point.
  Eigen::VectorXd in_mask = Eigen::VectorXd::Zero(src.vertices.rows());
  for (int v : tmpl.face_mask) in_mask[v] = 1.0;
  const ClosestPointQuery back(warped, src.faces);
  for (int v = 0; v < target.vertices.rows(); ++v) {
    SurfacePoint sp;
    double d;
    SINEW_CHECK(back.Closest(target.vertices.row(v).transpose(), &sp, &d));
    double m = 0;
    for (int k = 0; k < 3; ++k) m += sp.barycentric[k] * in_mask[src.faces(sp.triangle, k)];
    if (m >= 0.5) result.face_mask.push_back(v);
  }
  std::vector<char> mask(target.vertices.rows(), 0);
  for (int v : result.face_mask) mask[v] = 1;
  for (const MuscleCurve& c : result.muscles.curves)
    for (const SurfacePoint& p : c.points)
      for (int k = 0; k < 3; ++k) {
        char& m = mask[target.faces(p.triangle, k)];
        if (!m) {
          m = 1;
          ++result.mask_added_for_curves;
        }
      }
  result.face_mask.clear();
  for (int v = 0; v < int(mask.size()); ++v)
    if (mask[v]) result.face_mask.push_back(v);
  result.warped_joints.resize(kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) result.warped_joints[j] = warp.Apply(tmpl.joint_rest_positions[j]);
  return result;
}

}  // namespace sinew
