#include "model/template_transfer.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <functional>
#include <queue>

#include "core/error.h"
#include "core/logging.h"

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
  if (!(rest_length_tolerance > 0)) {
    SINEW_THROW_INPUT() << "rest_length_tolerance: expected > 0, got " << rest_length_tolerance;
  }
  if (marker_order_neighbours < 0) {
    SINEW_THROW_INPUT() << "marker_order_neighbours: expected >= 0, got " << marker_order_neighbours;
  }
  if (!(marker_order_min_sine >= 0 && marker_order_min_sine <= 1)) {
    SINEW_THROW_INPUT() << "marker_order_min_sine: expected in [0, 1], got " << marker_order_min_sine;
  }
  if (!(marker_order_margin >= 0 && marker_order_margin < marker_order_min_sine + 1e-12)) {
    SINEW_THROW_INPUT() << "marker_order_margin: expected in [0, marker_order_min_sine], got " << marker_order_margin;
  }
  if (register_iterations < 0) {
    SINEW_THROW_INPUT() << "register_iterations: expected >= 0, got " << register_iterations;
  }
  if (!(marker_max_move_mm >= 0 && std::isfinite(marker_max_move_mm))) {
    SINEW_THROW_INPUT() << "marker_max_move_mm: expected >= 0, got " << marker_max_move_mm;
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

TriangleGrid TriangleGrid::Build(const Eigen::MatrixX3d& V, const FaceMatrix& F) {
  SINEW_CHECK(F.rows() > 0);
  TriangleGrid g;
  const Eigen::Vector3d lo = V.colwise().minCoeff().transpose(), hi = V.colwise().maxCoeff().transpose();
  double edge = 0;
  for (int f = 0; f < F.rows(); ++f) edge += (V.row(F(f, 0)) - V.row(F(f, 1))).norm();
  edge /= F.rows();
  const Eigen::Vector3d extent = (hi - lo).cwiseMax(1e-9);
  g.cell = std::max(2.0 * edge, 1e-9);
  while ((extent / g.cell).array().ceil().prod() > 2e6) g.cell *= 1.5;
  g.origin = lo;
  for (int k = 0; k < 3; ++k) g.dims[k] = std::max(1, int(std::ceil(extent[k] / g.cell)));
  g.cells.assign(size_t(g.dims.prod()), {});
  for (int f = 0; f < F.rows(); ++f) {
    Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = a;
    for (int k = 1; k < 3; ++k) {
      a = a.cwiseMin(V.row(F(f, k)).transpose());
      b = b.cwiseMax(V.row(F(f, k)).transpose());
    }
    Eigen::Vector3i i0, i1;
    for (int k = 0; k < 3; ++k) {
      i0[k] = std::clamp(int(std::floor((a[k] - g.origin[k]) / g.cell)), 0, g.dims[k] - 1);
      i1[k] = std::clamp(int(std::floor((b[k] - g.origin[k]) / g.cell)), 0, g.dims[k] - 1);
    }
    for (int z = i0.z(); z <= i1.z(); ++z)
      for (int y = i0.y(); y <= i1.y(); ++y)
        for (int x = i0.x(); x <= i1.x(); ++x) g.cells[g.Index(x, y, z)].push_back(f);
  }
  return g;
}

bool IntersectRayTriangle(const Eigen::Vector3d& p,
                          const Eigen::Vector3d& d,
                          const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c,
                          double* t,
                          double* u,
                          double* v) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a, pv = d.cross(e2);
  const double det = e1.dot(pv);
  if (std::abs(det) < 1e-14) return false;
  const Eigen::Vector3d tv = p - a;
  *u = tv.dot(pv) / det;
  if (*u < 0 || *u > 1) return false;
  const Eigen::Vector3d qv = tv.cross(e1);
  *v = d.dot(qv) / det;
  if (*v < 0 || *u + *v > 1) return false;
  *t = e2.dot(qv) / det;
  return true;
}

ClosestPointQuery::ClosestPointQuery(const Eigen::MatrixX3d& V, const FaceMatrix& F)
    : V_(V), F_(F), grid_(TriangleGrid::Build(V, F)) {}

bool ClosestPointQuery::Closest(const Eigen::Vector3d& p,
                                SurfacePoint* point,
                                double* distance_mm,
                                const std::function<bool(int)>& accept) const {
  Eigen::Vector3i c;
  for (int k = 0; k < 3; ++k) c[k] = int(std::floor((p[k] - grid_.origin[k]) / grid_.cell));
  // Rings beyond this index distance lie wholly outside the grid.
  int max_ring = 0;
  for (int k = 0; k < 3; ++k) max_ring = std::max({max_ring, std::abs(c[k]), std::abs(c[k] - (grid_.dims[k] - 1))});
  double best = std::numeric_limits<double>::infinity();
  int best_f = -1;
  Eigen::Vector3d best_b(1, 0, 0);
  auto visit = [&](int x, int y, int z) {
    if (x < 0 || y < 0 || z < 0 || x >= grid_.dims.x() || y >= grid_.dims.y() || z >= grid_.dims.z()) return;
    for (int f : grid_.At(x, y, z)) {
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
    if (best_f >= 0 && best <= r * grid_.cell) break;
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
    double t = 0, u = 0, v = 0;
    if (!IntersectRayTriangle(y, n, a, b, c, &t, &u, &v)) continue;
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

// Markers keep their neighbours' order (issue 7): for each marker m and each pair (i, j) of its
// nearest template neighbours that is not nearly collinear there, the turning direction m → i → j
// about the skin normal at m stays the template's, by a margin on the sine. A marker of a violated
// pair is moved toward where its template neighbourhood, fitted onto the transferred one by a
// similarity (Procrustes), puts it, and re-projected; greedily, one marker at a time, only while
// the number of violated pairs falls, and never farther than marker_max_move_mm from its transfer.
using MarkerProjector = std::function<SurfacePoint(int marker, const Eigen::Vector3d& y, double* distance_mm)>;

void RestoreMarkerOrder(const Actor& tmpl,
                        const TriMesh& target,
                        const Eigen::MatrixX3d& dst_normals,
                        const TemplateTransferOptions& options,
                        double scale,
                        const MarkerProjector& project,
                        TemplateTransferResult* result) {
  const int num_markers = tmpl.markers.size();
  const int num_neighbours = std::min(options.marker_order_neighbours, num_markers - 1);
  if (num_neighbours < 2) return;
  auto normal_at = [](const SurfacePoint& sp, const FaceMatrix& F, const Eigen::MatrixX3d& N) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) n += sp.barycentric[k] * N.row(F(sp.triangle, k)).transpose();
    return n;
  };
  const TriMesh& src = tmpl.neutral;
  const Eigen::MatrixX3d src_normals = VertexNormals(src.vertices, src.faces);
  std::vector<MarkerDefinition>& markers = result->markers.markers;
  std::vector<Eigen::Vector3d> p_t(num_markers), n_t(num_markers), p_a(num_markers), n_a(num_markers);
  for (int m = 0; m < num_markers; ++m) {
    const SurfacePoint& st = tmpl.markers.markers[m].surface;
    p_t[m] = EvaluateSurfacePoint(st, src.vertices, src.faces, src_normals);
    n_t[m] = normal_at(st, src.faces, src_normals);
    p_a[m] = EvaluateSurfacePoint(markers[m].surface, target.vertices, target.faces, dst_normals);
    n_a[m] = normal_at(markers[m].surface, target.faces, dst_normals);
  }
  const std::vector<Eigen::Vector3d> p_transferred = p_a;
  auto sine = [](const Eigen::Vector3d& pm, const Eigen::Vector3d& pi, const Eigen::Vector3d& pj,
                 const Eigen::Vector3d& normal) {
    const Eigen::Vector3d u = pi - pm, w = pj - pm;
    const double d = u.norm() * w.norm() * normal.norm();
    return d > 0 ? u.cross(w).dot(normal) / d : 0.0;
  };
  // Template neighbourhoods and the ordered pairs.
  struct Pair {
    int m, i, j;
    double sign;
  };
  std::vector<std::vector<int>> neighbours(num_markers);
  std::vector<Pair> pairs;
  std::vector<std::vector<int>> pairs_of(num_markers);
  for (int m = 0; m < num_markers; ++m) {
    std::vector<std::pair<double, int>> nn;
    for (int k = 0; k < num_markers; ++k)
      if (k != m) nn.emplace_back((p_t[k] - p_t[m]).norm(), k);
    std::partial_sort(nn.begin(), nn.begin() + num_neighbours, nn.end());
    for (int x = 0; x < num_neighbours; ++x) neighbours[m].push_back(nn[x].second);
    for (int x = 0; x < num_neighbours; ++x)
      for (int y = x + 1; y < num_neighbours; ++y) {
        const int i = nn[x].second, j = nn[y].second;
        const double s = sine(p_t[m], p_t[i], p_t[j], n_t[m]);
        if (std::abs(s) < options.marker_order_min_sine) continue;
        for (int v : {m, i, j}) pairs_of[v].push_back(int(pairs.size()));
        pairs.push_back({m, i, j, s > 0 ? 1.0 : -1.0});
      }
  }
  // Violation of pair q with marker `moved` (if >= 0) at (p, n).
  auto violated = [&](int q, int moved, const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    const Pair& pr = pairs[q];
    auto pos = [&](int v) -> const Eigen::Vector3d& { return v == moved ? p : p_a[v]; };
    const Eigen::Vector3d& normal = pr.m == moved ? n : n_a[pr.m];
    return pr.sign * sine(pos(pr.m), pos(pr.i), pos(pr.j), normal) < options.marker_order_margin;
  };
  auto count_violated = [&] {
    int c = 0;
    for (int q = 0; q < int(pairs.size()); ++q) c += violated(q, -1, {}, {});
    return c;
  };
  // Where the template neighbourhood of m, fitted onto the current one, puts m.
  auto procrustes = [&](int m) {
    const std::vector<int>& nb = neighbours[m];
    Eigen::Vector3d ct = Eigen::Vector3d::Zero(), ca = Eigen::Vector3d::Zero();
    for (int v : nb) {
      ct += p_t[v];
      ca += p_a[v];
    }
    ct /= double(nb.size());
    ca /= double(nb.size());
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    double norm_t = 0;
    for (int v : nb) {
      H += (p_t[v] - ct) * (p_a[v] - ca).transpose();
      norm_t += (p_t[v] - ct).squaredNorm();
    }
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
    const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
    const double s = norm_t > 0 ? (svd.singularValues().asDiagonal() * D).trace() / norm_t : 1.0;
    return Eigen::Vector3d(ca + s * R * (p_t[m] - ct));
  };
  result->marker_order_violations_before = count_violated();
  const double max_move_mm = options.marker_max_move_mm * scale;
  std::vector<char> moved(num_markers, 0);
  bool ring_search = false;
  for (int iteration = 0; iteration < 4 * num_markers; ++iteration) {
    std::vector<char> candidate(num_markers, 0);
    bool any = false;
    for (int q = 0; q < int(pairs.size()); ++q)
      if (violated(q, -1, {}, {})) {
        for (int v : {pairs[q].m, pairs[q].i, pairs[q].j}) candidate[v] = 1;
        any = true;
      }
    if (!any) break;
    int best_marker = -1, best_delta = 0;
    double best_move = 0;
    SurfacePoint best_surface;
    for (int x = 0; x < num_markers; ++x) {
      if (!candidate[x]) continue;
      int before = 0;
      for (int q : pairs_of[x]) before += violated(q, -1, {}, {});
      // Candidates: toward the Procrustes position, then (a fallback when none of those helps)
      // rings about the marker in its tangent plane.
      const Eigen::Vector3d goal = procrustes(x);
      std::vector<Eigen::Vector3d> tries;
      for (double alpha : {1.0, 0.75, 0.5, 0.25}) tries.push_back(p_a[x] + alpha * (goal - p_a[x]));
      if (ring_search) {
        const Eigen::Vector3d n = n_a[x].normalized();
        const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
        for (double r : {0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0})
          for (int k = 0; k < 12; ++k) {
            const double a = 2.0 * M_PI * k / 12.0;
            tries.push_back(p_a[x] + r * scale * (std::cos(a) * e1 + std::sin(a) * e2));
          }
      }
      for (const Eigen::Vector3d& y : tries) {
        double d = 0;
        const SurfacePoint sp = project(x, y, &d);
        const Eigen::Vector3d p = EvaluateSurfacePoint(sp, target.vertices, target.faces, dst_normals);
        if ((p - p_transferred[x]).norm() > max_move_mm) continue;
        const Eigen::Vector3d n = normal_at(sp, target.faces, dst_normals);
        int after = 0;
        for (int q : pairs_of[x]) after += violated(q, x, p, n);
        const double move = (p - p_a[x]).norm();
        if (after - before < best_delta || (after - before == best_delta && best_marker >= 0 && move < best_move)) {
          best_delta = after - before;
          best_marker = x;
          best_move = move;
          best_surface = sp;
        }
      }
    }
    if (best_marker < 0 && !ring_search) {
      ring_search = true;
      continue;
    }
    if (best_marker < 0) break;  // no move helps
    ring_search = false;
    markers[best_marker].surface = best_surface;
    p_a[best_marker] = EvaluateSurfacePoint(best_surface, target.vertices, target.faces, dst_normals);
    n_a[best_marker] = normal_at(best_surface, target.faces, dst_normals);
    moved[best_marker] = 1;
  }
  result->marker_order_violations = count_violated();
  result->markers_moved_for_order = int(std::count(moved.begin(), moved.end(), 1));
  for (int m = 0; m < num_markers; ++m)
    result->max_marker_move_mm = std::max(result->max_marker_move_mm, (p_a[m] - p_transferred[m]).norm());
}

// Non-rigid registration of the warped template onto the new skin (a dense correspondence):
// each iteration pulls every template vertex toward its closest accepted point of the new skin
// and moves it by the smoothest displacement field near those pulls, minimising
//   Σ_i w_i ‖D_i − (c_i − x_i)‖² + λ Σ_(i,j) edges ‖D_i − D_j‖²
// by Gauss–Seidel, with λ relaxed from stiff to soft; pinned vertices (the landmarks, already
// exact) do not move. Pulls longer than max_pull_mm are ignored (w = 0).
Eigen::MatrixX3d RegisterSurface(const Eigen::MatrixX3d& start,
                                 const FaceMatrix& F,
                                 const std::vector<int>& pinned,
                                 const ClosestPointQuery& target_query,
                                 const TriMesh& target,
                                 const std::function<bool(int vertex, int face, const Eigen::Vector3d& normal)>& accept,
                                 int iterations,
                                 double max_pull_mm) {
  const int n = int(start.rows());
  std::vector<std::vector<int>> adj(n);
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      adj[F(f, k)].push_back(F(f, (k + 1) % 3));
      adj[F(f, (k + 1) % 3)].push_back(F(f, k));
    }
  for (auto& a : adj) {
    std::sort(a.begin(), a.end());
    a.erase(std::unique(a.begin(), a.end()), a.end());
  }
  std::vector<char> is_pinned(n, 0);
  for (int v : pinned) is_pinned[v] = 1;
  Eigen::MatrixX3d X = start;
  for (int it = 0; it < iterations; ++it) {
    const double lambda = 20.0 * std::pow(0.5, it);  // 20 → ~0.16 over 8 iterations
    const Eigen::MatrixX3d normals = VertexNormals(X, F);
    Eigen::MatrixX3d pull = Eigen::MatrixX3d::Zero(n, 3);
    Eigen::VectorXd w = Eigen::VectorXd::Zero(n);
    for (int v = 0; v < n; ++v) {
      if (is_pinned[v]) continue;
      const Eigen::Vector3d x = X.row(v).transpose(), nv = normals.row(v).transpose();
      SurfacePoint sp;
      double d = 0;
      if (!target_query.Closest(x, &sp, &d, [&](int f) { return accept(v, f, nv); })) continue;
      if (d > max_pull_mm) continue;
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) c += sp.barycentric[k] * target.vertices.row(target.faces(sp.triangle, k)).transpose();
      pull.row(v) = (c - x).transpose();
      w[v] = 1.0;
    }
    Eigen::MatrixX3d D = pull;
    for (int pass = 0; pass < 30; ++pass) {
      for (int v = 0; v < n; ++v) {
        if (is_pinned[v]) {
          D.row(v).setZero();
          continue;
        }
        Eigen::RowVector3d sum = w[v] * pull.row(v);
        for (int u : adj[v]) sum += lambda * D.row(u);
        const double denom = w[v] + lambda * double(adj[v].size());
        if (denom > 0) D.row(v) = sum / denom;
      }
    }
    X += D;
  }
  return X;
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
                                        const TemplateTransferOptions& options,
                                        const std::vector<char>& surface_faces) {
  options.Check();
  SINEW_CHECK(surface_faces.empty() || int(surface_faces.size()) == target.faces.rows());
  auto on_surface = [&](int f) { return surface_faces.empty() || surface_faces[f]; };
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
  const Eigen::MatrixX3d dst_normals = VertexNormals(target.vertices, target.faces);
  const ClosestPointQuery query(target.vertices, target.faces);
  // Normals of the warped template and of the new face: a point may only land on skin that faces
  // the same way (cos > min_normal_cos), so an upper-lip point does not jump under a larger nose.
  const Eigen::MatrixX3d dst_face_normals = FaceNormals(target.vertices, target.faces);
  constexpr double kMinNormalCos = 0.3;
  // The warped template, registered onto the new skin (on its allowed triangles, facing the same
  // way, each vertex near an opening on its own side): "warped" below means registered.
  const Eigen::MatrixX3d warped = RegisterSurface(
      warp.Apply(src.vertices), src.faces, tmpl.landmarks, query, target,
      [&](int v, int f, const Eigen::Vector3d& normal) {
        if (!on_surface(f) || dst_face_normals.row(f).dot(normal) <= kMinNormalCos) return false;
        int best = -1;
        for (int o = 0; o < kOpenings; ++o)
          if (src_near[o][v] < radius[o] && src_side[o][v] != 0 && (best < 0 || src_near[o][v] < src_near[best][v]))
            best = o;
        return best < 0 || dst_face_side[best][f] == (src_side[best][v] > 0 ? 1 : -1);
      },
      options.register_iterations, 15.0 * result.scale);
  const Eigen::MatrixX3d warped_normals = VertexNormals(warped, src.faces);
  // A template surface point (depth ignored) on the registered template.
  auto carried = [&](const SurfacePoint& sp) {
    Eigen::Vector3d y = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) y += sp.barycentric[k] * warped.row(src.faces(sp.triangle, k)).transpose();
    return y;
  };
  // Rays longer than this (mm, scaled by face size) fall back to the closest point.
  const double max_ray_mm = 8.0 * result.scale;

  // The side a template embedding must keep: the nearest opening within its radius.
  struct SideRule {
    int opening = -1, want = 0;
    double near = std::numeric_limits<double>::infinity();
  };
  auto side_of = [&](const SurfacePoint& sp) {
    SideRule rule;
    for (int o = 0; o < kOpenings; ++o) {
      double side = 0, near = 0;
      for (int k = 0; k < 3; ++k) {
        side += sp.barycentric[k] * src_side[o][src.faces(sp.triangle, k)];
        near += sp.barycentric[k] * src_near[o][src.faces(sp.triangle, k)];
      }
      if (near < radius[o] && near < rule.near && side != 0) {
        rule.near = near;
        rule.opening = o;
        rule.want = side > 0 ? 1 : -1;
      }
    }
    return rule;
  };
  auto warped_normal = [&](const SurfacePoint& sp) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) n += sp.barycentric[k] * warped_normals.row(src.faces(sp.triangle, k)).transpose();
    return Eigen::Vector3d(n.normalized());
  };
  // y (on the new face's side of the warp) onto the new skin: first along n, the warped template
  // normal (the point keeps its place across the skin where the new face bulges or steepens, e.g.
  // a larger nose base above the upper lip), then the closest point; always among triangles that
  // face like n and, near an opening, lie on the rule's side. `cast` false: the closest point only
  // (for small moves of a point already on the skin).
  auto project = [&](const Eigen::Vector3d& y, const Eigen::Vector3d& n, const SideRule& rule, bool cast, double* d) {
    auto facing = [&](int f) { return on_surface(f) && dst_face_normals.row(f).dot(n) > kMinNormalCos; };
    auto side_ok = [&](int f) { return rule.opening < 0 || dst_face_side[rule.opening][f] == rule.want; };
    SurfacePoint out;
    bool ok = cast && RayCast(target, y, n, max_ray_mm, [&](int f) { return side_ok(f) && facing(f); }, &out, d);
    if (!ok && rule.opening >= 0) ok = query.Closest(y, &out, d, [&](int f) { return side_ok(f) && facing(f); });
    if (!ok) ok = query.Closest(y, &out, d, facing);
    if (!ok) ok = query.Closest(y, &out, d, on_surface);
    if (!ok) SINEW_CHECK(query.Closest(y, &out, d));
    return out;
  };
  // A template embedding onto the new skin, keeping its depth.
  auto transfer = [&](const SurfacePoint& sp, double* d) {
    SurfacePoint out = project(carried(sp), warped_normal(sp), side_of(sp), true, d);
    out.depth_mm = sp.depth_mm;
    return out;
  };
  double sum = 0;
  long count = 0;
  auto record = [&](double d) {
    sum += d;
    ++count;
    result.max_projection_mm = std::max(result.max_projection_mm, d);
  };
  for (const MarkerDefinition& m : tmpl.markers.markers) result.side_constrained += side_of(m.surface).opening >= 0;
  for (const MuscleCurve& c : tmpl.muscles.curves)
    for (const SurfacePoint& p : c.points) result.side_constrained += side_of(p).opening >= 0;

  // Curves. A curve that comes out more than rest_length_tolerance longer or shorter than the
  // template's (scaled by face size) is re-placed by arc length along its template path: point k
  // at arc length s_k moves to s_a + f (s_k − s_a) (s_a the anchor: the end nearer to an opening
  // when one lies within its side radius — the landmarks pin the lips and lids best — else the
  // midpoint; beyond an end the path continues along its end segment), is embedded on the
  // template skin and transferred like any point; f is bisected until the transferred rest length
  // equals the template's scaled one.
  const Eigen::VectorXd template_lengths = CurveLengths(tmpl.muscles, src.vertices, src.faces);
  const ClosestPointQuery src_query(src.vertices, src.faces);
  result.muscles = tmpl.muscles;
  for (int c = 0; c < result.muscles.size(); ++c) {
    const MuscleCurve& tc = tmpl.muscles.curves[c];
    MuscleCurve& curve = result.muscles.curves[c];
    for (SurfacePoint& p : curve.points) {
      double d = 0;
      p = transfer(p, &d);
      record(d);
    }
    const double want = template_lengths[c] * result.scale;
    if (!(want > 0)) continue;
    auto ratio_of = [&](const MuscleCurve& x) {
      return CurveLength(x, target.vertices, target.faces, dst_normals) / want;
    };
    const double ratio = ratio_of(curve);
    if (std::abs(ratio - 1.0) <= options.rest_length_tolerance) continue;
    const int n = int(tc.points.size());
    std::vector<Eigen::Vector3d> path(n);
    std::vector<double> s(n, 0.0);
    for (int k = 0; k < n; ++k) {
      SurfacePoint on_skin = tc.points[k];
      on_skin.depth_mm = 0.0;
      path[k] = EvaluateSurfacePoint(on_skin, src.vertices, src.faces, src_normals);
      if (k) s[k] = s[k - 1] + (path[k] - path[k - 1]).norm();
    }
    if (!(s[n - 1] > 0)) continue;
    const double near_first = side_of(tc.points[0]).near, near_last = side_of(tc.points[n - 1]).near;
    const int anchor = std::isfinite(std::min(near_first, near_last)) ? (near_first <= near_last ? 0 : n - 1) : -1;
    const double s_anchor = anchor < 0 ? 0.5 * s[n - 1] : s[anchor];
    auto replaced = [&](double f) {
      MuscleCurve out = curve;
      for (int k = 0; k < n; ++k) {
        if (k == anchor) continue;
        const double sk = s_anchor + f * (s[k] - s_anchor);
        int i = 0;
        while (i < n - 2 && sk > s[i + 1]) ++i;
        const double len = s[i + 1] - s[i];
        const double t = len > 0 ? (sk - s[i]) / len : 0.0;
        SurfacePoint on_template;
        double d = 0;
        SINEW_CHECK(src_query.Closest(path[i] + t * (path[i + 1] - path[i]), &on_template, &d));
        on_template.depth_mm = tc.points[k].depth_mm;
        out.points[k] = transfer(on_template, &d);
      }
      return out;
    };
    // Where the template path does not carry over (a feature much smaller on the new face than
    // the face size says, e.g. a short philtrum), the curve walks the new skin instead: from the
    // anchor, each segment goes f × its scaled template length along the warped template
    // direction in the tangent plane and is projected back onto the skin (closest point, same
    // facing and side rules).
    const Eigen::Vector3d anchor_on_skin = [&] {
      SurfacePoint sp = curve.points[anchor < 0 ? 0 : anchor];
      sp.depth_mm = 0.0;
      return EvaluateSurfacePoint(sp, target.vertices, target.faces, dst_normals);
    }();
    auto walked = [&](double f) {
      MuscleCurve out = curve;
      const int a = anchor < 0 ? 0 : anchor;
      std::vector<Eigen::Vector3d> placed(n);
      placed[a] = anchor_on_skin;
      for (int dir : {+1, -1}) {
        for (int k = a + dir; k >= 0 && k < n; k += dir) {
          const int prev = k - dir;
          double d = 0;
          SurfacePoint here, there;
          SINEW_CHECK(src_query.Closest(path[k], &here, &d) && src_query.Closest(path[prev], &there, &d));
          Eigen::Vector3d step = carried(here) - carried(there);
          const double want_len = f * std::abs(s[k] - s[prev]) * result.scale;
          SurfacePoint at;
          SINEW_CHECK(query.Closest(placed[prev], &at, &d));
          Eigen::Vector3d normal = Eigen::Vector3d::Zero();
          for (int q = 0; q < 3; ++q) normal += at.barycentric[q] * dst_normals.row(target.faces(at.triangle, q)).transpose();
          normal.normalize();
          step -= step.dot(normal) * normal;
          if (!(step.norm() > 1e-9)) step = normal.unitOrthogonal();
          step.normalize();
          SurfacePoint on_template;
          SINEW_CHECK(src_query.Closest(path[k], &on_template, &d));
          const SideRule rule = side_of(on_template);
          double len = want_len;
          SurfacePoint sp;
          Eigen::Vector3d p = placed[prev];
          for (int iteration = 0; iteration < 4; ++iteration) {
            sp = project(placed[prev] + len * step, normal, rule, false, &d);
            sp.depth_mm = 0.0;
            p = EvaluateSurfacePoint(sp, target.vertices, target.faces, dst_normals);
            const double got = (p - placed[prev]).norm();
            if (!(got > 1e-9) || std::abs(got - want_len) < 1e-3 * want_len) break;
            len *= want_len / got;
          }
          placed[k] = p;
          sp.depth_mm = tc.points[k].depth_mm;
          out.points[k] = sp;
        }
      }
      return out;
    };
    // Bracket [lo, hi] with ratio(lo) < 1 < ratio(hi) for a long curve, the reverse for a short one.
    const bool too_long = ratio > 1.0;
    MuscleCurve best = curve;
    double best_error = std::abs(ratio - 1.0);
    for (const auto& place : {std::function<MuscleCurve(double)>(replaced), std::function<MuscleCurve(double)>(walked)}) {
      if (best_error <= options.rest_length_tolerance) break;
      double lo = too_long ? 0.25 : 1.0, hi = too_long ? 1.0 : 2.0;
      for (int iteration = 0; iteration < 40 && best_error > 1e-4; ++iteration) {
        const double f = iteration == 0 ? (too_long ? lo : hi) : 0.5 * (lo + hi);
        const MuscleCurve x = place(f);
        const double r = ratio_of(x);
        if (std::abs(r - 1.0) < best_error) {
          best_error = std::abs(r - 1.0);
          best = x;
        }
        if (iteration == 0) {
          if ((r - 1.0) * (ratio - 1.0) > 0) break;  // the bracket's far end does not cross
          continue;
        }
        if (r > 1.0) {
          hi = f;
        } else {
          lo = f;
        }
      }
    }
    curve = best;
    result.replaced_curves.push_back({tc.name, ratio, ratio_of(best)});
    SINEW_LOG(Info) << "template transfer: curve " << tc.name << " came out " << ratio
                    << " x the template's rest length (scaled by face size); re-placed along its path: "
                    << result.replaced_curves.back().ratio_after << " x";
  }

  // Markers.
  result.markers = tmpl.markers;
  for (MarkerDefinition& m : result.markers.markers) {
    double d = 0;
    m.surface = transfer(m.surface, &d);
    record(d);
  }
  result.mean_projection_mm = count ? sum / count : 0.0;
  RestoreMarkerOrder(tmpl, target, dst_normals, options, result.scale,
                     [&](int m, const Eigen::Vector3d& y, double* d) {
                       const SurfacePoint& sp = tmpl.markers.markers[m].surface;
                       SurfacePoint out = project(y, warped_normal(sp), side_of(sp), false, d);
                       out.depth_mm = sp.depth_mm;
                       return out;
                     },
                     &result);
  if (result.marker_order_violations_before > 0) {
    SINEW_LOG(Info) << "template transfer: moved " << result.markers_moved_for_order << " of "
                    << result.markers.size() << " markers (at most " << result.max_marker_move_mm
                    << " mm) to keep their neighbours' order; "
                    << result.marker_order_violations_before << " neighbour pairs violated before, "
                    << result.marker_order_violations << " after";
  }
  if (result.marker_order_violations > 0) {
    SINEW_LOG(Warning) << "template transfer: " << result.marker_order_violations
                       << " marker neighbour pairs change their order; check the landmarks";
  }

  // Face mask: the mask indicator of the closest warped-template point.
  Eigen::VectorXd in_mask = Eigen::VectorXd::Zero(src.vertices.rows());
  for (int v : tmpl.face_mask) in_mask[v] = 1.0;
  const ClosestPointQuery back(warped, src.faces);
  std::vector<char> vertex_on_surface(target.vertices.rows(), surface_faces.empty() ? 1 : 0);
  for (int f = 0; f < target.faces.rows(); ++f)
    if (on_surface(f))
      for (int k = 0; k < 3; ++k) vertex_on_surface[target.faces(f, k)] = 1;
  for (int v = 0; v < target.vertices.rows(); ++v) {
    if (!vertex_on_surface[v]) continue;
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
