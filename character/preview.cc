#include "character/preview.h"

#include <algorithm>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "character/deformation_transfer.h"
#include "core/error.h"
#include "core/file.h"
#include "core/media.h"
#include "model/character_package.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "review/rasterizer.h"
#include "solver/fit_mesh.h"

namespace sinew {
namespace {

// A frontal orthographic view of `V` framed by `frame` (the union of the panels' meshes), shaded,
// tinted by per-vertex `error` (mm; empty for none).
cv::Mat RenderPanel(const Eigen::MatrixX3d& V, const FaceMatrix& F, const Eigen::VectorXd& error, double scale_mm,
                    const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int height) {
  const double extent = std::max(hi.x() - lo.x(), hi.y() - lo.y()) * 1.05;
  const int width = int(height * (hi.x() - lo.x()) * 1.05 / extent) + 1;
  const double s = height / extent;
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  Eigen::MatrixX3d screen(V.rows(), 3);
  for (int v = 0; v < V.rows(); ++v) {
    screen.row(v) << width / 2.0 + s * (V(v, 0) - c.x()), height / 2.0 - s * (V(v, 1) - c.y()), 1000.0 - V(v, 2);
  }
  FragmentBuffer buffer;
  buffer.Reset(width, height);
  RasterizeMesh(screen, F, 0, CullMode::kNone, &buffer);
  const Eigen::MatrixX3d normals = VertexNormals(V, F);
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(40, 40, 40));
  const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.4, 1.0).normalized();
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (!buffer.Covered(x, y)) continue;
      const int i = buffer.Index(x, y), f = buffer.face_id[i];
      const Eigen::Vector3f b = buffer.barycentric[i];
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      double e = 0;
      for (int k = 0; k < 3; ++k) {
        n += b[k] * normals.row(F(f, k)).transpose();
        if (error.size() > 0) e += b[k] * error[F(f, k)];
      }
      const double shade = 0.25 + 0.75 * std::max(0.0, n.normalized().dot(light));
      const double t = std::clamp(e / scale_mm, 0.0, 1.0);
      // White to red with the error (BGR).
      const double r = 0.85, g = 0.85 * (1 - t), bl = 0.85 * (1 - t);
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(255 * shade * bl),
                                            cv::saturate_cast<uchar>(255 * shade * g),
                                            cv::saturate_cast<uchar>(255 * shade * r));
    }
  }
  return image;
}

}  // namespace

void CharacterPreviewOptions::Check() const {
  eval.Check();
  if (frames.empty()) SINEW_THROW_INPUT() << "--frames: at least one held-out frame is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (height < 64 || height > 4096) SINEW_THROW_INPUT() << "--height: expected 64..4096, got " << height;
  if (!(error_scale_mm > 0)) SINEW_THROW_INPUT() << "--error-scale-mm: expected > 0, got " << error_scale_mm;
}

std::vector<std::string> RenderCharacterPreview(const CharacterPreviewOptions& options) {
  options.Check();
  const CharacterEvalOptions& e = options.eval;
  const Puppet actor = ReadPuppet(e.actor_puppet_dir);
  const Puppet character = ReadPuppet(JoinPath(e.character_dir, "puppet"));
  const CharacterPackage package = ReadCharacter(e.character_package);
  const int n = actor.num_vertices();
  const ClipMeshes actor_meshes = ReadClipMeshes(JoinPath(e.holdout_dir, "actor_meshes.npy"), n);
  const ClipMeshes truth = ReadClipMeshes(JoinPath(e.holdout_dir, "character_meshes.npy"), n, actor_meshes.num_frames);
  for (int f : options.frames) {
    if (f < 0 || f >= actor_meshes.num_frames) {
      SINEW_THROW_INPUT() << "--frames: frame " << f << " is outside the held-out frames [0, " << actor_meshes.num_frames
                          << ")";
    }
  }
  FitMeshOptions fit;
  const FitMeshModel model = MakeFitMeshModel(actor, fit);
  const DeformationTransfer dt(actor.neutral, package.neutral.vertices, actor.faces);
  MakeDirectories(options.out_dir);
  std::vector<std::string> written;
  for (int f : options.frames) {
    const Eigen::MatrixX3d a = actor_meshes.Frame(f), c = truth.Frame(f);
    const FitMeshResult r = FitMesh(model, a, fit);
    const Eigen::MatrixX3d s = character.EvaluateMesh(r.theta, r.gamma, nullptr, character.strain_mapping);
    const Eigen::MatrixX3d d = dt.Transfer(a);
    // Frame on the face mask of the actor and the truth.
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (int v : actor.face_mask) {
      lo = lo.cwiseMin(a.row(v).transpose()).cwiseMin(c.row(v).transpose());
      hi = hi.cwiseMax(a.row(v).transpose()).cwiseMax(c.row(v).transpose());
    }
    const Eigen::VectorXd es = (s - c).rowwise().norm(), ed = (d - c).rowwise().norm();
    std::vector<cv::Mat> panels = {RenderPanel(a, actor.faces, {}, 1, lo, hi, options.height),
                                   RenderPanel(c, actor.faces, {}, 1, lo, hi, options.height),
                                   RenderPanel(s, actor.faces, es, options.error_scale_mm, lo, hi, options.height),
                                   RenderPanel(d, actor.faces, ed, options.error_scale_mm, lo, hi, options.height)};
    const char* labels[4] = {"actor", "character truth", "sinew", "deformation transfer"};
    for (int k = 0; k < 4; ++k) {
      cv::putText(panels[k], labels[k], cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 1,
                  cv::LINE_AA);
    }
    cv::Mat row;
    cv::hconcat(panels, row);
    char name[64];
    std::snprintf(name, sizeof(name), "frame_%06d.png", f);
    const std::string path = JoinPath(options.out_dir, name);
    if (!media::WriteImage(path, row)) SINEW_THROW_INPUT() << path << ": cannot write";
    written.push_back(path);
  }
  return written;
}

}  // namespace sinew
