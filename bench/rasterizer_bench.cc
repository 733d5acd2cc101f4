// Speed of the software rasteriser (review/rasterizer.h) and plate writing: ms per frame for a
// 1280 x 720 render of a sphere-like mesh at ~20k and ~170k triangles, seen by a pinhole camera.
// Usage: rasterizer_bench [frames]

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "core/allocator.h"
#include "core/file.h"
#include "review/image_io.h"
#include "review/rasterizer.h"

namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// A UV sphere with rings x segments quads (about 2 rings segments triangles), outward CCW faces.
void Sphere(double radius, int rings, int segments, Eigen::MatrixX3d* V, sinew::FaceMatrix* F) {
  V->resize((rings + 1) * (segments + 1), 3);
  for (int r = 0; r <= rings; ++r) {
    const double theta = M_PI * r / rings;
    for (int s = 0; s <= segments; ++s) {
      const double phi = 2 * M_PI * s / segments;
      V->row(r * (segments + 1) + s) << radius * std::sin(theta) * std::cos(phi),
          radius * std::cos(theta), radius * std::sin(theta) * std::sin(phi);
    }
  }
  F->resize(2 * rings * segments, 3);
  int f = 0;
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = r * (segments + 1) + s, b = a + 1, c = a + segments + 1, d = c + 1;
      F->row(f++) << a, c, d;
      F->row(f++) << a, d, b;
    }
  }
}

void Run(int rings, int segments, int frames) {
  Eigen::MatrixX3d V;
  sinew::FaceMatrix F;
  Sphere(80.0, rings, segments, &V, &F);
  const int width = 1280, height = 720;
  const double f = 700, cx = width / 2.0, cy = height / 2.0, distance = 200;
  Eigen::MatrixX3d screen(V.rows(), 3);
  sinew::FragmentBuffer buffer;
  for (sinew::CullMode cull : {sinew::CullMode::kNone, sinew::CullMode::kBack}) {
    double total_ms = 0;
    int covered = 0;
    for (int frame = 0; frame < frames; ++frame) {
      // Spin the mesh a little each frame so nothing is cached between frames.
      const double angle = 0.01 * frame;
      const double c = std::cos(angle), s = std::sin(angle);
      for (int i = 0; i < V.rows(); ++i) {
        const double x = c * V(i, 0) + s * V(i, 2), z = -s * V(i, 0) + c * V(i, 2) + distance;
        screen.row(i) << f * x / z + cx, f * V(i, 1) / z + cy, z;
      }
      const Clock::time_point start = Clock::now();
      buffer.Reset(width, height);
      sinew::RasterizeMesh(screen, F, 0, cull, &buffer);
      total_ms += Ms(Clock::now() - start);
      if (frame == 0) {
        for (int id : buffer.mesh_id) covered += id >= 0;
      }
    }
    std::printf(
        "rasterise %dx%d, %ld triangles, cull %s: %.2f ms/frame (Reset included), "
        "%d px covered\n",
        width, height, static_cast<long>(F.rows()), sinew::ToString(cull), total_ms / frames,
        covered);
  }
}

void WriteTimings(int frames) {
  cv::Mat plate(720, 1280, CV_32FC1);
  for (int y = 0; y < plate.rows; ++y) {
    for (int x = 0; x < plate.cols; ++x) plate.at<float>(y, x) = (x ^ y) % 256 / 255.0f;
  }
  // A scratch folder of the system's temporary directory, removed afterwards.
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("sinew_rasterizer_bench_" + std::to_string(getpid())))
                              .string();
  sinew::MakeDirectories(dir);
  for (const std::string name : {"plate.png", "plate.exr"}) {
    const Clock::time_point start = Clock::now();
    for (int i = 0; i < frames; ++i) sinew::WritePlate(dir + "/" + name, plate);
    std::printf("write 1280x720 gray %s: %.2f ms/frame\n", name.c_str(),
                Ms(Clock::now() - start) / frames);
  }
  std::filesystem::remove_all(dir);
}

}  // namespace

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  const int frames = argc > 1 ? std::max(1, std::atoi(argv[1])) : 50;
  Run(70, 143, frames);           // ~20k triangles
  Run(200, 425, frames / 5 + 1);  // ~170k triangles (N ~ 85k vertices)
  WriteTimings(std::max(1, frames / 10));
  return 0;
}
