#pragma once
// Pseudo-inverse marker-to-mesh (DESIGN §5.5, paper §7.1, §B.1): the MAP target mesh under a PCA
// prior built from the training meshes, one frame at a time, tolerant of missing markers.
//
//   X = X̄ + U c            X: 3N stacked vertices (x0 y0 z0 x1 …), mm, head space
//   m = S X + o + noise     m: 3M stacked markers, S: 3M × 3N selection (barycentric rows), o: offsets
//   c* = (U_oᵀU_o + σ_n² Λ⁻¹)⁻¹ U_oᵀ (m_o − S_o X̄ − o_o)      over the observed marker rows o,
//
// where U_o = S_o U. c ~ N(0, Λ) is the prior and σ_n the marker noise. The r × r normal matrix
// depends only on which markers are visible, so its Cholesky factor is cached per visibility pattern
// (LRU). The target is never materialised at full resolution unless asked (FullTarget).

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace sinew {

// A marker embedded on the skin: the barycentric combination of a triangle's three vertices plus a
// fixed offset (head space, mm). Weights usually sum to 1 but this is not required.
struct MarkerEmbedding {
  Eigen::Vector3i vertices = Eigen::Vector3i::Zero();
  Eigen::Vector3d weights = Eigen::Vector3d(1.0 / 3, 1.0 / 3, 1.0 / 3);
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();
};

// The PCA prior X = X̄ + U c, c ~ N(0, diag(variances)). Same fields as model/puppet.h's PcaPrior
// (kept separate so the solver builds while the puppet is in progress):
// PseudoInversePrior{puppet.prior.mean, puppet.prior.basis, puppet.prior.variances}.
struct PseudoInversePrior {
  Eigen::VectorXd mean;       // 3N, mm.
  Eigen::MatrixXd basis;      // 3N × r, columns in mm per unit coefficient.
  Eigen::VectorXd variances;  // r, > 0 (mm² per unit basis column when U is orthonormal).

  int num_vertices() const { return static_cast<int>(mean.size() / 3); }
  int num_components() const { return static_cast<int>(basis.cols()); }
  // Throws InputError naming the bad field (sizes, finiteness, non-positive variance).
  void Check() const;
};

struct PseudoInverseOptions {
  // Marker noise standard deviation σ_n, in millimetres; > 0. Smaller trusts the markers more
  // (1e-3 nearly interpolates them), larger leans on the prior.
  double noise_mm = 0.5;
  // Cholesky factors kept, one per visibility pattern; the least recently used is evicted. >= 1.
  int max_cache_entries = 256;
  // Threads for Solve (0: all cores). Coefficients never depend on it.
  int threads = 0;
  // Outlier rejection in Solve: after each solve, visible markers whose residual exceeds
  // max(outlier_min_mm, outlier_mad_factor · 1.4826 · median residual) are dropped and the frame
  // is solved again, for at most `outlier_passes` passes (0 disables). A mislabelled or stray
  // marker then cannot bend the target; the prior keeps a dropped marker's region plausible.
  int outlier_passes = 3;
  double outlier_min_mm = 2.0;
  double outlier_mad_factor = 5.0;

  void Check() const;  // Throws InputError naming the bad field.
};

// Outcome of a batch solve. Cache counters are exact with threads = 1; with more threads two
// workers may both miss on a new pattern, so hits/misses can vary (the coefficients do not).
struct PseudoInverseSummary {
  int frames = 0;
  int frames_without_markers = 0;  // Solved to the prior mean (c = 0).
  int cache_hits = 0;
  int cache_misses = 0;
  int cache_evictions = 0;
};

// Visibility per frame and marker: F × M, true where the marker was observed.
using VisibilityMask = Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic>;

struct PseudoInverseResult {
  Eigen::MatrixXd coefficients;  // F × r.
  // The visible markers kept after outlier rejection (F × M); `rejected` counts the others.
  VisibilityMask inliers;
  int rejected = 0;
  PseudoInverseSummary summary;
};

// True where all three coordinates of a marker are finite; `markers` is F × 3M.
VisibilityMask VisibleWhereFinite(const Eigen::MatrixXd& markers);

// Builds the sparse 3M × 3N selection matrix of marker embeddings (one row per marker coordinate).
// Throws InputError on a vertex id outside [0, num_vertices) or a non-finite weight/offset.
Eigen::SparseMatrix<double> MarkerSelectionMatrix(const std::vector<MarkerEmbedding>& markers,
                                                  int num_vertices);

class PseudoInverse {
 public:
  // From per-marker embeddings; the offsets are the embeddings' offset_mm.
  PseudoInverse(const PseudoInverseOptions& options,
                PseudoInversePrior prior,
                const std::vector<MarkerEmbedding>& markers);
  // From a sparse selection S (3M × 3N) and offsets (3M, mm).
  PseudoInverse(const PseudoInverseOptions& options,
                PseudoInversePrior prior,
                const Eigen::SparseMatrix<double>& selection,
                const Eigen::VectorXd& offsets_mm);
  ~PseudoInverse();
  PseudoInverse(PseudoInverse&&) noexcept;
  PseudoInverse& operator=(PseudoInverse&&) noexcept;

  int num_markers() const { return num_markers_; }
  int num_components() const { return prior_.num_components(); }
  int num_vertices() const { return prior_.num_vertices(); }
  const PseudoInversePrior& prior() const { return prior_; }
  const PseudoInverseOptions& options() const { return options_; }

  // One frame. `markers` 3M stacked (mm, head space); `visible` M flags. Values of invisible
  // markers are ignored (may be NaN); a visible non-finite value throws InputError.
  // Returns c (r). With no visible marker c = 0 (the prior mean).
  Eigen::VectorXd SolveFrame(const Eigen::VectorXd& markers, const std::vector<bool>& visible) const;
  // A batch: `markers` F × 3M, `visible` F × M. Frames are solved in parallel (options.threads);
  // row t of the result depends only on row t of the input.
  PseudoInverseResult Solve(const Eigen::MatrixXd& markers, const VisibilityMask& visible) const;

  // Target positions X̄_sub + U_sub c at `vertex_ids` (#ids × 3, mm) for one frame.
  Eigen::MatrixX3d TargetAt(const Eigen::VectorXd& coefficients,
                            const std::vector<int>& vertex_ids) const;
  // The same for every frame: F × 3·#ids (stacked per frame).
  Eigen::MatrixXd TargetsAt(const Eigen::MatrixXd& coefficients,
                            const std::vector<int>& vertex_ids) const;
  // The whole mesh (#V × 3) for one frame; only for `--write-targets` and debugging.
  Eigen::MatrixX3d FullTarget(const Eigen::VectorXd& coefficients) const;
  // Model markers S X + o for coefficients c (3M, mm).
  Eigen::VectorXd MarkersFor(const Eigen::VectorXd& coefficients) const;

  // Cache counters accumulated over the object's life.
  PseudoInverseSummary cache_stats() const;
  int cache_size() const;

 private:
  struct Factor;
  class Cache;
  void Init(const Eigen::SparseMatrix<double>& selection, const Eigen::VectorXd& offsets_mm);
  Eigen::VectorXd SolveOne(const double* markers, int stride, const std::vector<bool>& visible,
                           PseudoInverseSummary* stats) const;
  std::shared_ptr<const Factor> GetFactor(const std::vector<bool>& visible,
                                          PseudoInverseSummary* stats) const;

  PseudoInverseOptions options_;
  PseudoInversePrior prior_;
  int num_markers_ = 0;
  Eigen::MatrixXd marker_basis_;   // S U, 3M × r.
  Eigen::VectorXd marker_mean_;    // S X̄ + o, 3M.
  Eigen::VectorXd prior_precision_;  // σ_n² / Λ, r.
  // AᵀA over every marker row (lower triangle): a pattern with few markers missing is this less
  // the missing rows' products (a few rank updates instead of one over all 3M rows).
  Eigen::MatrixXd full_normal_;
  std::unique_ptr<Cache> cache_;
};

}  // namespace sinew
