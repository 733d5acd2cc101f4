#include "review/rasterizer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "core/error.h"

namespace sinew {
namespace {

// Vertices are snapped to 1/kSubpixel px; pixel centres sit at kSubpixel * x + kHalfPixel.
constexpr int64_t kSubpixelBits = 8;
constexpr int64_t kSubpixel = int64_t{1} << kSubpixelBits;
constexpr int64_t kHalfPixel = kSubpixel / 2;
// Beyond this the edge-function products could overflow int64 (2 * 2^30 * 2^30 < 2^63).
constexpr double kGuardBandPx = static_cast<double>(1 << 21);

int64_t FloorDiv(int64_t a, int64_t b) {  // b > 0
  return a >= 0 ? a / b : -((-a + b - 1) / b);
}
int64_t CeilDiv(int64_t a, int64_t b) { return -FloorDiv(-a, b); }

// An edge a -> b of a positively oriented triangle. E(p) = dx (py - ay) - dy (px - ax) is
// positive inside. Pixels exactly on the edge belong to the triangle only for a top or left edge
// (interior to its right, or below a horizontal edge): then E >= 0 is inside, otherwise E >= 1.
struct Edge {
  int64_t dx, dy, ax, ay;
  int64_t bias;  // 0 for top-left edges, -1 otherwise; E + bias >= 0 is inside
  Edge(int64_t x0, int64_t y0, int64_t x1, int64_t y1) : dx(x1 - x0), dy(y1 - y0), ax(x0), ay(y0) {
    const bool top_left = dy < 0 || (dy == 0 && dx > 0);
    bias = top_left ? 0 : -1;
  }
  int64_t At(int64_t px, int64_t py) const { return dx * (py - ay) - dy * (px - ax); }
};

}  // namespace

void FragmentBuffer::Reset(int new_width, int new_height) {
  SINEW_CHECK(new_width >= 0 && new_height >= 0) << new_width << "x" << new_height;
  width = new_width;
  height = new_height;
  const size_t n = static_cast<size_t>(width) * static_cast<size_t>(height);
  depth.assign(n, std::numeric_limits<float>::infinity());
  mesh_id.assign(n, -1);
  face_id.assign(n, -1);
  barycentric.assign(n, Eigen::Vector3f::Zero());
}

bool FragmentBuffer::Covered(int x, int y) const {
  if (x < 0 || y < 0 || x >= width || y >= height) return false;
  return mesh_id[Index(x, y)] >= 0;
}

const char* ToString(CullMode mode) {
  switch (mode) {
    case CullMode::kNone:
      return "none";
    case CullMode::kBack:
      return "back";
  }
  return "?";
}

CullMode CullModeFromString(const std::string& name) {
  if (name == "none") return CullMode::kNone;
  if (name == "back") return CullMode::kBack;
  SINEW_THROW_INPUT() << "cull mode: expected \"none\" or \"back\", got \"" << name << "\"";
}

void RasterizeMesh(const Eigen::MatrixX3d& screen,
                   const FaceMatrix& faces,
                   int mesh_id,
                   CullMode cull,
                   FragmentBuffer* buffer,
                   double near_mm) {
  SINEW_CHECK(buffer != nullptr);
  SINEW_CHECK_GE(mesh_id, 0);
  const int width = buffer->width, height = buffer->height;
  const size_t n = static_cast<size_t>(width) * static_cast<size_t>(height);
  SINEW_CHECK(buffer->depth.size() == n && buffer->mesh_id.size() == n &&
              buffer->face_id.size() == n && buffer->barycentric.size() == n)
      << "FragmentBuffer not Reset()";
  if (width == 0 || height == 0) return;
  const int num_vertices = static_cast<int>(screen.rows());

  float* depth = buffer->depth.data();
  int* mesh_ids = buffer->mesh_id.data();
  int* face_ids = buffer->face_id.data();
  Eigen::Vector3f* barycentric = buffer->barycentric.data();

  for (int f = 0; f < faces.rows(); ++f) {
    int ids[3] = {faces(f, 0), faces(f, 1), faces(f, 2)};
    int64_t xs[3], ys[3];
    double inv_z[3];
    bool usable = true;
    for (int k = 0; k < 3; ++k) {
      SINEW_CHECK(ids[k] >= 0 && ids[k] < num_vertices)
          << "face " << f << " vertex id " << ids[k] << " of " << num_vertices;
      const double u = screen(ids[k], 0), v = screen(ids[k], 1), z = screen(ids[k], 2);
      if (!(z > near_mm) || !std::isfinite(z) || !(std::abs(u) <= kGuardBandPx) ||
          !(std::abs(v) <= kGuardBandPx)) {
        usable = false;
        break;
      }
      // Round half up (an inlined floor, unlike llround's library call).
      xs[k] = static_cast<int64_t>(std::floor(u * kSubpixel + 0.5));
      ys[k] = static_cast<int64_t>(std::floor(v * kSubpixel + 0.5));
      inv_z[k] = 1.0 / z;
    }
    if (!usable) continue;

    // Signed area (twice) in snapped units; > 0 is a back face (see the header).
    const int64_t area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0]);
    if (area == 0) continue;
    if (cull == CullMode::kBack && area > 0) continue;
    // Orient positively; slot[k] is the face corner held in position k.
    int slot[3] = {0, 1, 2};
    if (area < 0) {
      std::swap(xs[1], xs[2]);
      std::swap(ys[1], ys[2]);
      std::swap(inv_z[1], inv_z[2]);
      std::swap(slot[1], slot[2]);
    }
    const double area_d = static_cast<double>(area < 0 ? -area : area);

    // Pixel range whose centres lie within the snapped bounding box, clipped to the image.
    const int64_t min_x = std::min({xs[0], xs[1], xs[2]}), max_x = std::max({xs[0], xs[1], xs[2]});
    const int64_t min_y = std::min({ys[0], ys[1], ys[2]}), max_y = std::max({ys[0], ys[1], ys[2]});
    const int64_t x_begin = std::max<int64_t>(0, CeilDiv(min_x - kHalfPixel, kSubpixel));
    const int64_t x_end = std::min<int64_t>(width - 1, FloorDiv(max_x - kHalfPixel, kSubpixel));
    const int64_t y_begin = std::max<int64_t>(0, CeilDiv(min_y - kHalfPixel, kSubpixel));
    const int64_t y_end = std::min<int64_t>(height - 1, FloorDiv(max_y - kHalfPixel, kSubpixel));
    if (x_begin > x_end || y_begin > y_end) continue;

    // Edge k is opposite vertex k, so E_k / area is the screen-space weight of vertex k.
    const Edge e0(xs[1], ys[1], xs[2], ys[2]);
    const Edge e1(xs[2], ys[2], xs[0], ys[0]);
    const Edge e2(xs[0], ys[0], xs[1], ys[1]);
    const int64_t px0 = x_begin * kSubpixel + kHalfPixel;
    const int64_t py0 = y_begin * kSubpixel + kHalfPixel;
    int64_t row0 = e0.At(px0, py0) + e0.bias;
    int64_t row1 = e1.At(px0, py0) + e1.bias;
    int64_t row2 = e2.At(px0, py0) + e2.bias;
    const int64_t step_x0 = -e0.dy * kSubpixel, step_y0 = e0.dx * kSubpixel;
    const int64_t step_x1 = -e1.dy * kSubpixel, step_y1 = e1.dx * kSubpixel;
    const int64_t step_x2 = -e2.dy * kSubpixel, step_y2 = e2.dx * kSubpixel;

    for (int64_t y = y_begin; y <= y_end; ++y) {
      int64_t w0 = row0, w1 = row1, w2 = row2;
      const size_t row_index = static_cast<size_t>(y) * static_cast<size_t>(width);
      bool entered = false;
      for (int64_t x = x_begin; x <= x_end; ++x) {
        if ((w0 | w1 | w2) >= 0) {
          entered = true;
          // Unbiased edge values: the (non-negative) screen-space weights times the area.
          const double q0 = static_cast<double>(w0 - e0.bias) * inv_z[0];
          const double q1 = static_cast<double>(w1 - e1.bias) * inv_z[1];
          const double q2 = static_cast<double>(w2 - e2.bias) * inv_z[2];
          const double q = q0 + q1 + q2;
          const size_t index = row_index + static_cast<size_t>(x);
          // Depth z = area / q; hidden fragments are rejected without the division.
          if (area_d < static_cast<double>(depth[index]) * q) {
            const double inv_q = 1.0 / q;
            const float z = static_cast<float>(area_d * inv_q);
            if (z < depth[index]) {
              depth[index] = z;
              mesh_ids[index] = mesh_id;
              face_ids[index] = f;
              Eigen::Vector3f& b = barycentric[index];
              b[slot[0]] = static_cast<float>(q0 * inv_q);
              b[slot[1]] = static_cast<float>(q1 * inv_q);
              b[slot[2]] = static_cast<float>(q2 * inv_q);
            }
          }
        } else if (entered) {
          break;  // a triangle's row span is convex: nothing more to the right
        }
        w0 += step_x0;
        w1 += step_x1;
        w2 += step_x2;
      }
      row0 += step_y0;
      row1 += step_y1;
      row2 += step_y2;
    }
  }
}

bool IsVisible(const FragmentBuffer& buffer, double u, double v, double z_mm, double tolerance_mm) {
  if (!(z_mm > 0.0) || !std::isfinite(u) || !std::isfinite(v)) return false;
  const double fx = std::floor(u), fy = std::floor(v);
  if (fx < 0 || fy < 0 || fx >= buffer.width || fy >= buffer.height) return false;
  const int x = static_cast<int>(fx), y = static_cast<int>(fy);
  const int index = buffer.Index(x, y);
  if (buffer.mesh_id[index] < 0) return true;
  return z_mm <= static_cast<double>(buffer.depth[index]) + tolerance_mm;
}

}  // namespace sinew
