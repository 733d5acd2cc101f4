#include "review/rasterizer.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <vector>

#include "core/error.h"
#include "core/random.h"

namespace sinew {
namespace {

// Per-pixel number of triangles covering it, each triangle rasterised into its own buffer.
std::vector<int> CoverageCounts(const Eigen::MatrixX3d& screen,
                                const FaceMatrix& faces,
                                int width,
                                int height) {
  std::vector<int> counts(width * height, 0);
  FragmentBuffer buffer;
  for (int f = 0; f < faces.rows(); ++f) {
    buffer.Reset(width, height);
    RasterizeMesh(screen, faces.row(f), 0, CullMode::kNone, &buffer);
    for (int i = 0; i < width * height; ++i) counts[i] += buffer.mesh_id[i] >= 0 ? 1 : 0;
  }
  return counts;
}

// Signed area as in rasterizer.h: < 0 is front-facing.
double SignedArea(const Eigen::MatrixX3d& s, int a, int b, int c) {
  return (s(b, 0) - s(a, 0)) * (s(c, 1) - s(a, 1)) - (s(b, 1) - s(a, 1)) * (s(c, 0) - s(a, 0));
}

struct Pinhole {
  double f = 800, cx = 320, cy = 240;
  Eigen::MatrixX3d Project(const Eigen::MatrixX3d& points) const {
    Eigen::MatrixX3d screen(points.rows(), 3);
    for (int i = 0; i < points.rows(); ++i) {
      const double z = points(i, 2);
      screen.row(i) << f * points(i, 0) / z + cx, f * points(i, 1) / z + cy, z;
    }
    return screen;
  }
  Eigen::Vector3d Ray(double u, double v) const { return {(u - cx) / f, (v - cy) / f, 1.0}; }
};

// A UV sphere, faces oriented counter-clockwise seen from outside.
void Sphere(const Eigen::Vector3d& centre,
            double radius,
            int rings,
            int segments,
            Eigen::MatrixX3d* V,
            FaceMatrix* F) {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  vertices.push_back(centre + Eigen::Vector3d(0, radius, 0));
  for (int r = 1; r < rings; ++r) {
    const double theta = M_PI * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * M_PI * s / segments;
      vertices.push_back(centre + radius * Eigen::Vector3d(std::sin(theta) * std::cos(phi),
                                                           std::cos(theta),
                                                           std::sin(theta) * std::sin(phi)));
    }
  }
  vertices.push_back(centre + Eigen::Vector3d(0, -radius, 0));
  const int bottom = static_cast<int>(vertices.size()) - 1;
  auto ring = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) {
    faces.emplace_back(0, ring(1, s), ring(1, s + 1));
    faces.emplace_back(bottom, ring(rings - 1, s + 1), ring(rings - 1, s));
    for (int r = 1; r + 1 < rings; ++r) {
      faces.emplace_back(ring(r, s), ring(r + 1, s), ring(r + 1, s + 1));
      faces.emplace_back(ring(r, s), ring(r + 1, s + 1), ring(r, s + 1));
    }
  }
  V->resize(vertices.size(), 3);
  for (size_t i = 0; i < vertices.size(); ++i) V->row(i) = vertices[i];
  F->resize(faces.size(), 3);
  for (size_t i = 0; i < faces.size(); ++i) {
    Eigen::Vector3i face = faces[i];
    const Eigen::Vector3d a = vertices[face[0]], b = vertices[face[1]], c = vertices[face[2]];
    if ((b - a).cross(c - a).dot((a + b + c) / 3 - centre) < 0) std::swap(face[1], face[2]);
    F->row(i) = face;
  }
}

TEST(Rasterizer, ResetEmptiesEveryPixel) {
  FragmentBuffer buffer;
  buffer.Reset(7, 5);
  ASSERT_EQ(buffer.depth.size(), 35u);
  for (int y = 0; y < 5; ++y) {
    for (int x = 0; x < 7; ++x) {
      EXPECT_FALSE(buffer.Covered(x, y));
      EXPECT_EQ(buffer.face_id[buffer.Index(x, y)], -1);
      EXPECT_TRUE(std::isinf(buffer.depth[buffer.Index(x, y)]));
    }
  }
  EXPECT_FALSE(buffer.Covered(-1, 0));
  EXPECT_FALSE(buffer.Covered(7, 0));
  EXPECT_FALSE(buffer.Covered(0, 5));
}

TEST(Rasterizer, SquareOfTwoTrianglesCoversEachPixelOnce) {
  // Corners and the diagonal pass exactly through pixel centres: the top-left rule decides.
  Eigen::MatrixX3d screen(4, 3);
  screen << 2.5, 2.5, 100, 2.5, 12.5, 100, 12.5, 12.5, 100, 12.5, 2.5, 100;
  FaceMatrix faces(2, 3);
  faces << 0, 1, 2, 0, 2, 3;
  ASSERT_LT(SignedArea(screen, 0, 1, 2), 0);  // front-facing
  const int width = 16, height = 16;
  const std::vector<int> counts = CoverageCounts(screen, faces, width, height);
  int diagonal_pixels = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      // Left and top edges included, right and bottom excluded: pixels 2..11.
      const bool inside = x >= 2 && x <= 11 && y >= 2 && y <= 11;
      EXPECT_EQ(counts[y * width + x], inside ? 1 : 0) << x << "," << y;
      diagonal_pixels += inside && x == y;
    }
  }
  EXPECT_EQ(diagonal_pixels, 10);

  // Both triangles into one buffer: 100 pixels, each tagged with one of the two faces.
  FragmentBuffer buffer;
  buffer.Reset(width, height);
  RasterizeMesh(screen, faces, 3, CullMode::kBack, &buffer);
  int covered = 0;
  for (int i = 0; i < width * height; ++i) {
    if (buffer.mesh_id[i] < 0) continue;
    ++covered;
    EXPECT_EQ(buffer.mesh_id[i], 3);
    EXPECT_TRUE(buffer.face_id[i] == 0 || buffer.face_id[i] == 1);
    EXPECT_NEAR(buffer.depth[i], 100.0f, 1e-4);
  }
  EXPECT_EQ(covered, 100);
}

TEST(Rasterizer, VertexInPixelFloor) {
  // A small triangle around (5.3, 7.6) lands in pixel (5, 7) only.
  Eigen::MatrixX3d screen(3, 3);
  screen << 5.0, 7.1, 10, 5.1, 8.0, 10, 5.95, 7.2, 10;
  FaceMatrix faces(1, 3);
  faces << 0, 1, 2;
  const std::vector<int> counts = CoverageCounts(screen, faces, 10, 10);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(counts[i], i == 7 * 10 + 5 ? 1 : 0) << i;
}

// A jittered grid filling [x0, x1] x [y0, y1]; interior vertices optionally on the half-pixel
// lattice so that many edges pass exactly through pixel centres.
void JitteredGrid(int nx,
                  int ny,
                  double x0,
                  double y0,
                  double x1,
                  double y1,
                  bool on_centres,
                  uint64_t seed,
                  Eigen::MatrixX3d* screen,
                  FaceMatrix* faces) {
  Random rng(seed);
  screen->resize((nx + 1) * (ny + 1), 3);
  const double hx = (x1 - x0) / nx, hy = (y1 - y0) / ny;
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      double x = x0 + i * hx, y = y0 + j * hy;
      if (i > 0 && i < nx) x += rng.Uniform(-0.35, 0.35) * hx;
      if (j > 0 && j < ny) y += rng.Uniform(-0.35, 0.35) * hy;
      if (on_centres) {
        if (i > 0 && i < nx) x = std::floor(x) + 0.5;
        if (j > 0 && j < ny) y = std::floor(y) + 0.5;
      }
      screen->row(j * (nx + 1) + i) << x, y, rng.Uniform(50, 60);
    }
  }
  faces->resize(2 * nx * ny, 3);
  int f = 0;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      if (rng.Bernoulli(0.5)) {
        faces->row(f++) << a, c, d;
        faces->row(f++) << a, d, b;
      } else {
        faces->row(f++) << a, c, b;
        faces->row(f++) << b, c, d;
      }
    }
  }
}

TEST(Rasterizer, SharedEdgesAreWatertight) {
  const int width = 64, height = 48;
  for (const bool on_centres : {false, true}) {
    for (uint64_t seed = 1; seed <= 4; ++seed) {
      Eigen::MatrixX3d screen;
      FaceMatrix faces;
      JitteredGrid(9, 7, 3.2, 4.7, 58.9, 43.1, on_centres, seed, &screen, &faces);
      for (int f = 0; f < faces.rows(); ++f) {
        ASSERT_LE(SignedArea(screen, faces(f, 0), faces(f, 1), faces(f, 2)), 0);  // no folds
      }
      // Either winding covers the same pixels.
      FaceMatrix reversed = faces;
      reversed.col(1).swap(reversed.col(2));
      for (const FaceMatrix* F : {&faces, &reversed}) {
        const std::vector<int> counts = CoverageCounts(screen, *F, width, height);
        for (int y = 0; y < height; ++y) {
          for (int x = 0; x < width; ++x) {
            const double cx = x + 0.5, cy = y + 0.5;
            const bool inside = cx > 3.2 && cx < 58.9 && cy > 4.7 && cy < 43.1;
            ASSERT_EQ(counts[y * width + x], inside ? 1 : 0)
                << "pixel " << x << "," << y << " seed " << seed << " on_centres " << on_centres;
          }
        }
      }
    }
  }
}

TEST(Rasterizer, FanAroundPixelCentreVertex) {
  // Many triangles sharing a vertex at a pixel centre: that pixel is covered exactly once.
  const int n = 12;
  Eigen::MatrixX3d screen(n + 1, 3);
  screen.row(0) << 20.5, 20.5, 10;
  for (int i = 0; i < n; ++i) {
    const double a = -2 * M_PI * i / n;  // counter-clockwise on the y-down image
    screen.row(i + 1) << 20.5 + 10 * std::cos(a), 20.5 + 10 * std::sin(a), 10;
  }
  FaceMatrix faces(n, 3);
  for (int i = 0; i < n; ++i) faces.row(i) << 0, 1 + i, 1 + (i + 1) % n;
  const std::vector<int> counts = CoverageCounts(screen, faces, 41, 41);
  EXPECT_EQ(counts[20 * 41 + 20], 1);
  for (int c : counts) EXPECT_LE(c, 1);
}

TEST(Rasterizer, DepthTestKeepsNearerFragment) {
  Eigen::MatrixX3d near_tri(3, 3), far_tri(3, 3);
  near_tri << 2, 2, 100, 2, 30, 100, 30, 2, 100;
  far_tri << 5, 5, 200, 5, 35, 200, 35, 5, 200;
  FaceMatrix face(1, 3);
  face << 0, 1, 2;
  for (const bool near_first : {true, false}) {
    FragmentBuffer buffer;
    buffer.Reset(40, 40);
    if (near_first) {
      RasterizeMesh(near_tri, face, 0, CullMode::kNone, &buffer);
      RasterizeMesh(far_tri, face, 1, CullMode::kNone, &buffer);
    } else {
      RasterizeMesh(far_tri, face, 1, CullMode::kNone, &buffer);
      RasterizeMesh(near_tri, face, 0, CullMode::kNone, &buffer);
    }
    const int overlap = buffer.Index(8, 8), far_only = buffer.Index(30, 6);
    EXPECT_EQ(buffer.mesh_id[overlap], 0);
    EXPECT_FLOAT_EQ(buffer.depth[overlap], 100.0f);
    EXPECT_EQ(buffer.mesh_id[far_only], 1);
    EXPECT_FLOAT_EQ(buffer.depth[far_only], 200.0f);
  }
}

TEST(Rasterizer, IntersectingTrianglesResolvePerPixel) {
  // Two triangles crossing in depth: each pixel shows whichever is nearer there.
  Eigen::MatrixX3d screen(6, 3);
  screen << 0, 0, 100, 0, 40, 100, 40, 20, 300,  // depth grows with u
      40, 0, 100, 0, 20, 300, 40, 40, 100;       // depth shrinks with u
  FaceMatrix faces(2, 3);
  faces << 0, 1, 2, 3, 4, 5;
  FragmentBuffer buffer;
  buffer.Reset(40, 40);
  RasterizeMesh(screen, faces, 0, CullMode::kNone, &buffer);
  EXPECT_EQ(buffer.face_id[buffer.Index(8, 20)], 0);
  EXPECT_EQ(buffer.face_id[buffer.Index(32, 20)], 1);
}

TEST(Rasterizer, PerspectiveCorrectBarycentricsMatchRayCast) {
  const Pinhole camera;
  Eigen::MatrixX3d points(3, 3);
  points << -40, -30, 150, 30, -20, 400, 0, 40, 250;  // strongly slanted in depth
  const Eigen::MatrixX3d screen = camera.Project(points);
  FaceMatrix face(1, 3);
  face << 0, 1, 2;
  FragmentBuffer buffer;
  buffer.Reset(640, 480);
  RasterizeMesh(screen, face, 0, CullMode::kNone, &buffer);

  Eigen::Matrix3d system;
  system.col(0) = (points.row(1) - points.row(0)).transpose();
  system.col(1) = (points.row(2) - points.row(0)).transpose();
  int covered = 0;
  double max_affine_difference = 0;
  for (int y = 0; y < buffer.height; ++y) {
    for (int x = 0; x < buffer.width; ++x) {
      if (!buffer.Covered(x, y)) continue;
      ++covered;
      const int i = buffer.Index(x, y);
      // Ray through the pixel centre against the triangle: t d = P0 + b1 (P1-P0) + b2 (P2-P0).
      const Eigen::Vector3d d = camera.Ray(x + 0.5, y + 0.5);
      system.col(2) = -d;
      const Eigen::Vector3d solution = system.lu().solve(-points.row(0).transpose());
      const Eigen::Vector3d expected(1 - solution[0] - solution[1], solution[0], solution[1]);
      const Eigen::Vector3f& b = buffer.barycentric[i];
      EXPECT_NEAR(b.sum(), 1.0, 1e-5);
      ASSERT_NEAR((b.cast<double>() - expected).cwiseAbs().maxCoeff(), 0.0, 2e-4)
          << "pixel " << x << "," << y;
      const Eigen::Vector3d hit = solution[2] * d;
      EXPECT_NEAR(buffer.depth[i], hit.z(), 0.05);
      const Eigen::Vector3d from_barycentric = points.transpose() * b.cast<double>();
      EXPECT_NEAR((from_barycentric - hit).norm(), 0.0, 0.1);
      // Screen-space (affine) weights differ: the test would catch a missing perspective divide.
      // Screen-space weights are proportional to b_i z_i.
      const Eigen::Vector3d lz = expected.cwiseProduct(points.col(2));
      const Eigen::Vector3d affine = lz / lz.sum();
      max_affine_difference = std::max(max_affine_difference, (affine - expected).norm());
    }
  }
  EXPECT_GT(covered, 5000);
  EXPECT_GT(max_affine_difference, 0.05);
}

TEST(Rasterizer, BackFaceCulling) {
  const Pinhole camera;
  // Counter-clockwise seen from the camera (outward normal towards -z).
  Eigen::MatrixX3d points(3, 3);
  points << 0, 0, 200, 0, 20, 200, 20, 0, 200;
  ASSERT_LT((Eigen::Vector3d(points.row(1) - points.row(0)))
                .cross(Eigen::Vector3d(points.row(2) - points.row(0)))
                .z(),
            0);
  const Eigen::MatrixX3d screen = camera.Project(points);
  FaceMatrix front(1, 3), back(1, 3);
  front << 0, 1, 2;
  back << 0, 2, 1;
  auto count = [&](const FaceMatrix& F, CullMode cull) {
    FragmentBuffer buffer;
    buffer.Reset(640, 480);
    RasterizeMesh(screen, F, 0, cull, &buffer);
    int n = 0;
    for (int id : buffer.mesh_id) n += id >= 0;
    return n;
  };
  const int front_pixels = count(front, CullMode::kBack);
  EXPECT_GT(front_pixels, 1000);
  EXPECT_EQ(count(back, CullMode::kBack), 0);
  EXPECT_EQ(count(back, CullMode::kNone), front_pixels);
  EXPECT_EQ(count(front, CullMode::kNone), front_pixels);
}

TEST(Rasterizer, ClosedMeshCullingDoesNotChangeTheImage) {
  const Pinhole camera;
  Eigen::MatrixX3d V;
  FaceMatrix F;
  Sphere(Eigen::Vector3d(10, -5, 300), 60, 24, 48, &V, &F);
  const Eigen::MatrixX3d screen = camera.Project(V);
  FragmentBuffer culled, unculled;
  culled.Reset(640, 480);
  unculled.Reset(640, 480);
  RasterizeMesh(screen, F, 0, CullMode::kBack, &culled);
  RasterizeMesh(screen, F, 0, CullMode::kNone, &unculled);
  int covered = 0, same_face = 0;
  for (int i = 0; i < 640 * 480; ++i) {
    ASSERT_EQ(culled.mesh_id[i], unculled.mesh_id[i]) << i;
    if (culled.mesh_id[i] < 0) continue;
    ++covered;
    same_face += culled.face_id[i] == unculled.face_id[i];
    const int f = culled.face_id[i];
    EXPECT_LT(SignedArea(screen, F(f, 0), F(f, 1), F(f, 2)), 0);
  }
  EXPECT_GT(covered, 20000);
  EXPECT_GE(same_face, covered - covered / 200);
}

TEST(Rasterizer, TrianglesAtOrBehindTheNearPlaneAreSkipped) {
  Eigen::MatrixX3d screen(3, 3);
  FaceMatrix face(1, 3);
  face << 0, 1, 2;
  auto covered = [&](double z_last, double near_mm) {
    screen << 1, 1, 50, 1, 30, 50, 30, 1, z_last;
    FragmentBuffer buffer;
    buffer.Reset(32, 32);
    RasterizeMesh(screen, face, 0, CullMode::kNone, &buffer, near_mm);
    int n = 0;
    for (int id : buffer.mesh_id) n += id >= 0;
    return n;
  };
  EXPECT_GT(covered(50, 1.0), 300);
  EXPECT_EQ(covered(0.5, 1.0), 0);
  EXPECT_EQ(covered(1.0, 1.0), 0);  // z <= near
  EXPECT_EQ(covered(-20, 1.0), 0);
  EXPECT_GT(covered(0.5, 0.1), 300);
  EXPECT_EQ(covered(std::numeric_limits<double>::quiet_NaN(), 1.0), 0);
}

TEST(Rasterizer, ClipsToTheImage) {
  const int width = 64, height = 48;
  FaceMatrix face(1, 3);
  face << 0, 1, 2;
  auto rasterize = [&](const Eigen::MatrixX3d& screen) {
    FragmentBuffer buffer;
    buffer.Reset(width, height);
    RasterizeMesh(screen, face, 0, CullMode::kNone, &buffer);
    return buffer;
  };
  // Covers the whole image.
  Eigen::MatrixX3d huge(3, 3);
  huge << -5000, -5000, 10, -5000, 9000, 10, 9000, -5000, 10;
  FragmentBuffer buffer = rasterize(huge);
  for (int id : buffer.mesh_id) ASSERT_EQ(id, 0);
  // Entirely off-screen, on each side.
  for (const Eigen::Vector2d& offset : {Eigen::Vector2d(100, 0), Eigen::Vector2d(-100, 0),
                                        Eigen::Vector2d(0, 100), Eigen::Vector2d(0, -100)}) {
    Eigen::MatrixX3d off(3, 3);
    off << 10, 10, 10, 10, 30, 10, 30, 10, 10;
    off.col(0).array() += offset.x();
    off.col(1).array() += offset.y();
    buffer = rasterize(off);
    for (int id : buffer.mesh_id) ASSERT_EQ(id, -1);
  }
  // Partly off-screen: matches a brute-force inside test (pixels exactly on an edge skipped).
  Random rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::MatrixX3d screen(3, 3);
    for (int k = 0; k < 3; ++k) {
      // Multiples of 1/256 px: snapping is exact, so the brute force sees the same triangle.
      screen.row(k) << std::round(rng.Uniform(-60, 124) * 256) / 256,
          std::round(rng.Uniform(-50, 98) * 256) / 256, 20;
    }
    buffer = rasterize(screen);
    const double area = SignedArea(screen, 0, 1, 2);
    int checked = 0;
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        const Eigen::Vector2d p(x + 0.5, y + 0.5);
        double e[3];
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector2d a = screen.row((k + 1) % 3).head<2>();
          const Eigen::Vector2d b = screen.row((k + 2) % 3).head<2>();
          e[k] = ((b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x())) *
                 (area > 0 ? 1 : -1);
        }
        if (e[0] == 0 || e[1] == 0 || e[2] == 0) continue;
        ++checked;
        const bool inside = area != 0 && e[0] > 0 && e[1] > 0 && e[2] > 0;
        ASSERT_EQ(buffer.Covered(x, y), inside) << "trial " << trial << " pixel " << x << "," << y;
      }
    }
    EXPECT_GT(checked, width * height / 2);
  }
}

TEST(Rasterizer, SkipsVerticesBeyondTheGuardBand) {
  Eigen::MatrixX3d screen(3, 3);
  screen << 1, 1, 10, 1, 30, 10, 1e7, 1, 10;
  FaceMatrix face(1, 3);
  face << 0, 1, 2;
  FragmentBuffer buffer;
  buffer.Reset(32, 32);
  RasterizeMesh(screen, face, 0, CullMode::kNone, &buffer);
  for (int id : buffer.mesh_id) EXPECT_EQ(id, -1);
}

TEST(Rasterizer, Deterministic) {
  const Pinhole camera;
  Eigen::MatrixX3d V;
  FaceMatrix F;
  Sphere(Eigen::Vector3d(0, 0, 250), 80, 16, 32, &V, &F);
  const Eigen::MatrixX3d screen = camera.Project(V);
  FragmentBuffer a, b;
  a.Reset(640, 480);
  b.Reset(640, 480);
  RasterizeMesh(screen, F, 2, CullMode::kNone, &a);
  RasterizeMesh(screen, F, 2, CullMode::kNone, &b);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.face_id, b.face_id);
  for (size_t i = 0; i < a.barycentric.size(); ++i) ASSERT_EQ(a.barycentric[i], b.barycentric[i]);
}

TEST(Rasterizer, IsVisible) {
  Eigen::MatrixX3d screen(3, 3);
  screen << 0, 0, 100, 0, 40, 100, 40, 0, 100;
  FaceMatrix face(1, 3);
  face << 0, 1, 2;
  FragmentBuffer buffer;
  buffer.Reset(40, 40);
  RasterizeMesh(screen, face, 0, CullMode::kNone, &buffer);
  EXPECT_TRUE(IsVisible(buffer, 5.2, 5.7, 90));      // in front of the surface
  EXPECT_TRUE(IsVisible(buffer, 5.2, 5.7, 100.4));   // on it, within tolerance
  EXPECT_FALSE(IsVisible(buffer, 5.2, 5.7, 101.0));  // behind it
  EXPECT_TRUE(IsVisible(buffer, 5.2, 5.7, 101.0, 2.0));
  EXPECT_TRUE(IsVisible(buffer, 38.5, 38.5, 500));  // empty pixel
  EXPECT_FALSE(IsVisible(buffer, -0.1, 5, 50));     // outside the image
  EXPECT_FALSE(IsVisible(buffer, 5, 40.0, 50));
  EXPECT_FALSE(IsVisible(buffer, 5, 5, -50));  // behind the camera
}

TEST(Rasterizer, CullModeNames) {
  EXPECT_EQ(CullModeFromString(ToString(CullMode::kNone)), CullMode::kNone);
  EXPECT_EQ(CullModeFromString(ToString(CullMode::kBack)), CullMode::kBack);
  EXPECT_THROW(CullModeFromString("front"), InputError);
}

}  // namespace
}  // namespace sinew
