#include "solver/pseudo_inverse.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <list>
#include <mutex>
#include <unordered_map>
#include <utility>

#include "core/error.h"
#include "core/parallel.h"

namespace sinew {

void PseudoInversePrior::Check() const {
  if (mean.size() == 0 || mean.size() % 3 != 0) {
    SINEW_THROW_INPUT() << "PseudoInversePrior.mean: expected 3N values (N >= 1), got " << mean.size();
  }
  if (basis.rows() != mean.size()) {
    SINEW_THROW_INPUT() << "PseudoInversePrior.basis: expected " << mean.size() << " rows (3N), got "
                        << basis.rows();
  }
  if (basis.cols() < 1) SINEW_THROW_INPUT() << "PseudoInversePrior.basis: expected at least one component";
  if (variances.size() != basis.cols()) {
    SINEW_THROW_INPUT() << "PseudoInversePrior.variances: expected " << basis.cols()
                        << " values (one per basis column), got " << variances.size();
  }
  if (!mean.allFinite()) SINEW_THROW_INPUT() << "PseudoInversePrior.mean: expected finite values";
  if (!basis.allFinite()) SINEW_THROW_INPUT() << "PseudoInversePrior.basis: expected finite values";
  for (int i = 0; i < variances.size(); ++i) {
    if (!std::isfinite(variances[i]) || variances[i] <= 0) {
      SINEW_THROW_INPUT() << "PseudoInversePrior.variances[" << i << "]: expected a finite value > 0, got "
                          << variances[i];
    }
  }
}

void PseudoInverseOptions::Check() const {
  if (!std::isfinite(noise_mm) || noise_mm <= 0) {
    SINEW_THROW_INPUT() << "PseudoInverseOptions.noise_mm: expected a finite value > 0 mm, got "
                        << noise_mm;
  }
  if (max_cache_entries < 1) {
    SINEW_THROW_INPUT() << "PseudoInverseOptions.max_cache_entries: expected >= 1, got "
                        << max_cache_entries;
  }
  if (threads < 0) {
    SINEW_THROW_INPUT() << "PseudoInverseOptions.threads: expected >= 0 (0: all cores), got "
                        << threads;
  }
  if (outlier_passes < 0) {
    SINEW_THROW_INPUT() << "PseudoInverseOptions.outlier_passes: expected >= 0, got " << outlier_passes;
  }
  if (!std::isfinite(outlier_min_mm) || outlier_min_mm <= 0) {
    SINEW_THROW_INPUT() << "PseudoInverseOptions.outlier_min_mm: expected a finite value > 0 mm, got "
                        << outlier_min_mm;
  }
  if (!std::isfinite(outlier_mad_factor) || outlier_mad_factor <= 0) {
    SINEW_THROW_INPUT() << "PseudoInverseOptions.outlier_mad_factor: expected a finite value > 0, got "
                        << outlier_mad_factor;
  }
}

VisibilityMask VisibleWhereFinite(const Eigen::MatrixXd& markers) {
  if (markers.cols() % 3 != 0) {
    SINEW_THROW_INPUT() << "markers: expected 3M columns (x y z per marker), got " << markers.cols();
  }
  const int m = static_cast<int>(markers.cols() / 3);
  VisibilityMask visible(markers.rows(), m);
  for (int t = 0; t < markers.rows(); ++t) {
    for (int k = 0; k < m; ++k) {
      visible(t, k) = std::isfinite(markers(t, 3 * k)) && std::isfinite(markers(t, 3 * k + 1)) &&
                      std::isfinite(markers(t, 3 * k + 2));
    }
  }
  return visible;
}

Eigen::SparseMatrix<double> MarkerSelectionMatrix(const std::vector<MarkerEmbedding>& markers,
                                                  int num_vertices) {
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(markers.size() * 9);
  for (size_t k = 0; k < markers.size(); ++k) {
    const MarkerEmbedding& e = markers[k];
    if (!e.weights.allFinite() || !e.offset_mm.allFinite()) {
      SINEW_THROW_INPUT() << "markers[" << k << "]: expected finite weights and offset_mm";
    }
    for (int j = 0; j < 3; ++j) {
      const int v = e.vertices[j];
      if (v < 0 || v >= num_vertices) {
        SINEW_THROW_INPUT() << "markers[" << k << "].vertices[" << j << "]: expected a vertex id in [0, "
                            << num_vertices << "), got " << v;
      }
      for (int d = 0; d < 3; ++d) {
        triplets.emplace_back(static_cast<int>(3 * k + d), 3 * v + d, e.weights[j]);
      }
    }
  }
  Eigen::SparseMatrix<double> s(static_cast<int>(3 * markers.size()), 3 * num_vertices);
  s.setFromTriplets(triplets.begin(), triplets.end());  // Duplicate vertices are summed.
  return s;
}

// The cached solve for one visibility pattern: Cholesky of U_oᵀU_o + σ²Λ⁻¹ and the observed rows.
struct PseudoInverse::Factor {
  Eigen::LLT<Eigen::MatrixXd> llt;
  std::vector<int> rows;  // Observed rows of the 3M marker vector.
};

// LRU map from a visibility bitmask to its factor. The key is the mask itself (hashed), so equal
// hashes of different masks can never share a factor.
class PseudoInverse::Cache {
 public:
  explicit Cache(int capacity) : capacity_(capacity) {}

  std::shared_ptr<const Factor> Find(const std::string& key, PseudoInverseSummary* stats) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = map_.find(key);
    if (it == map_.end()) {
      ++total_.cache_misses;
      if (stats) ++stats->cache_misses;
      return nullptr;
    }
    lru_.splice(lru_.begin(), lru_, it->second);
    ++total_.cache_hits;
    if (stats) ++stats->cache_hits;
    return it->second->second;
  }

  // Inserts (or returns the entry another thread inserted first).
  std::shared_ptr<const Factor> Insert(const std::string& key, std::shared_ptr<const Factor> f,
                                       PseudoInverseSummary* stats) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = map_.find(key);
    if (it != map_.end()) return it->second->second;
    lru_.emplace_front(key, std::move(f));
    map_.emplace(key, lru_.begin());
    while (static_cast<int>(lru_.size()) > capacity_) {
      map_.erase(lru_.back().first);
      lru_.pop_back();
      ++total_.cache_evictions;
      if (stats) ++stats->cache_evictions;
    }
    return lru_.front().second;
  }

  PseudoInverseSummary total() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return total_;
  }
  int size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(lru_.size());
  }

 private:
  using Entry = std::pair<std::string, std::shared_ptr<const Factor>>;
  int capacity_;
  mutable std::mutex mutex_;
  std::list<Entry> lru_;  // Most recently used first.
  std::unordered_map<std::string, std::list<Entry>::iterator> map_;
  PseudoInverseSummary total_;
};

PseudoInverse::PseudoInverse(const PseudoInverseOptions& options,
                             PseudoInversePrior prior,
                             const std::vector<MarkerEmbedding>& markers)
    : options_(options), prior_(std::move(prior)) {
  options_.Check();
  prior_.Check();
  const Eigen::SparseMatrix<double> s = MarkerSelectionMatrix(markers, prior_.num_vertices());
  Eigen::VectorXd offsets(3 * markers.size());
  for (size_t k = 0; k < markers.size(); ++k) offsets.segment<3>(3 * k) = markers[k].offset_mm;
  Init(s, offsets);
}

PseudoInverse::PseudoInverse(const PseudoInverseOptions& options,
                             PseudoInversePrior prior,
                             const Eigen::SparseMatrix<double>& selection,
                             const Eigen::VectorXd& offsets_mm)
    : options_(options), prior_(std::move(prior)) {
  options_.Check();
  prior_.Check();
  Init(selection, offsets_mm);
}

PseudoInverse::~PseudoInverse() = default;
PseudoInverse::PseudoInverse(PseudoInverse&&) noexcept = default;
PseudoInverse& PseudoInverse::operator=(PseudoInverse&&) noexcept = default;

void PseudoInverse::Init(const Eigen::SparseMatrix<double>& selection,
                         const Eigen::VectorXd& offsets_mm) {
  if (selection.cols() != prior_.mean.size()) {
    SINEW_THROW_INPUT() << "selection: expected " << prior_.mean.size() << " columns (3N), got "
                        << selection.cols();
  }
  if (selection.rows() == 0 || selection.rows() % 3 != 0) {
    SINEW_THROW_INPUT() << "selection: expected 3M rows (M >= 1 markers), got " << selection.rows();
  }
  if (offsets_mm.size() != selection.rows()) {
    SINEW_THROW_INPUT() << "offsets_mm: expected " << selection.rows() << " values (3M), got "
                        << offsets_mm.size();
  }
  if (!offsets_mm.allFinite()) SINEW_THROW_INPUT() << "offsets_mm: expected finite values";
  for (int k = 0; k < selection.outerSize(); ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(selection, k); it; ++it) {
      if (!std::isfinite(it.value())) SINEW_THROW_INPUT() << "selection: expected finite weights";
    }
  }
  num_markers_ = static_cast<int>(selection.rows() / 3);
  marker_basis_ = selection * prior_.basis;
  marker_mean_ = selection * prior_.mean + offsets_mm;
  const double s2 = options_.noise_mm * options_.noise_mm;
  prior_precision_ = s2 * prior_.variances.cwiseInverse();
  full_normal_ = Eigen::MatrixXd::Zero(marker_basis_.cols(), marker_basis_.cols());
  full_normal_.selfadjointView<Eigen::Lower>().rankUpdate(marker_basis_.transpose());
  cache_ = std::make_unique<Cache>(options_.max_cache_entries);
}

std::shared_ptr<const PseudoInverse::Factor> PseudoInverse::GetFactor(
    const std::vector<bool>& visible, PseudoInverseSummary* stats) const {
  // Key: the visibility bitmask packed into bytes.
  std::string key((visible.size() + 7) / 8, '\0');
  for (size_t k = 0; k < visible.size(); ++k) {
    if (visible[k]) key[k / 8] = static_cast<char>(key[k / 8] | (1 << (k % 8)));
  }
  if (auto f = cache_->Find(key, stats)) return f;

  auto f = std::make_shared<Factor>();
  for (int k = 0; k < num_markers_; ++k) {
    if (!visible[k]) continue;
    for (int d = 0; d < 3; ++d) f->rows.push_back(3 * k + d);
  }
  const int r = num_components();
  const int missing = 3 * num_markers_ - int(f->rows.size());
  Eigen::MatrixXd normal;
  if (missing < int(f->rows.size())) {
    // The full normal matrix less the missing rows.
    Eigen::MatrixXd a_m(missing, r);
    int i = 0;
    for (int k = 0; k < num_markers_; ++k) {
      if (visible[k]) continue;
      for (int d = 0; d < 3; ++d) a_m.row(i++) = marker_basis_.row(3 * k + d);
    }
    normal = full_normal_;
    if (missing > 0) normal.selfadjointView<Eigen::Lower>().rankUpdate(a_m.transpose(), -1.0);
  } else {
    Eigen::MatrixXd a_o(f->rows.size(), r);
    for (size_t i = 0; i < f->rows.size(); ++i) a_o.row(i) = marker_basis_.row(f->rows[i]);
    normal = Eigen::MatrixXd::Zero(r, r);
    normal.selfadjointView<Eigen::Lower>().rankUpdate(a_o.transpose());
  }
  normal.diagonal() += prior_precision_;
  normal = normal.selfadjointView<Eigen::Lower>();
  f->llt.compute(normal);
  // σ_n > 0 and Λ > 0 make the matrix positive definite; failure means a broken prior.
  SINEW_CHECK(f->llt.info() == Eigen::Success) << "pseudo-inverse normal matrix not SPD";
  return cache_->Insert(key, std::move(f), stats);
}

Eigen::VectorXd PseudoInverse::SolveOne(const double* markers, int stride,
                                        const std::vector<bool>& visible,
                                        PseudoInverseSummary* stats) const {
  const int r = num_components();
  bool any = false;
  for (int k = 0; k < num_markers_; ++k) {
    if (!visible[k]) continue;
    any = true;
    for (int d = 0; d < 3; ++d) {
      if (!std::isfinite(markers[(3 * k + d) * stride])) {
        SINEW_THROW_INPUT() << "markers: marker " << k
                            << " is flagged visible but has a non-finite coordinate";
      }
    }
  }
  if (!any) {
    if (stats) ++stats->frames_without_markers;
    return Eigen::VectorXd::Zero(r);
  }
  const std::shared_ptr<const Factor> f = GetFactor(visible, stats);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(r);
  for (int row : f->rows) {
    rhs += marker_basis_.row(row).transpose() * (markers[row * stride] - marker_mean_[row]);
  }
  return f->llt.solve(rhs);
}

Eigen::VectorXd PseudoInverse::SolveFrame(const Eigen::VectorXd& markers,
                                          const std::vector<bool>& visible) const {
  if (markers.size() != 3 * num_markers_) {
    SINEW_THROW_INPUT() << "markers: expected " << 3 * num_markers_ << " values (3M), got "
                        << markers.size();
  }
  if (static_cast<int>(visible.size()) != num_markers_) {
    SINEW_THROW_INPUT() << "visible: expected " << num_markers_ << " flags, got " << visible.size();
  }
  return SolveOne(markers.data(), 1, visible, nullptr);
}

PseudoInverseResult PseudoInverse::Solve(const Eigen::MatrixXd& markers,
                                         const VisibilityMask& visible) const {
  if (markers.cols() != 3 * num_markers_) {
    SINEW_THROW_INPUT() << "markers: expected " << 3 * num_markers_ << " columns (3M), got "
                        << markers.cols();
  }
  if (visible.rows() != markers.rows() || visible.cols() != num_markers_) {
    SINEW_THROW_INPUT() << "visible: expected " << markers.rows() << " × " << num_markers_
                        << " flags, got " << visible.rows() << " × " << visible.cols();
  }
  const int frames = static_cast<int>(markers.rows());
  PseudoInverseResult result;
  result.coefficients.resize(frames, num_components());
  result.summary.frames = frames;
  std::vector<PseudoInverseSummary> stats(frames);
  // Column-major storage: frame t's coordinates are markers(t, j), j-th at data + t + j * rows.
  result.inliers = visible;
  std::vector<int> rejected(frames, 0);
  ParallelFor(0, frames, options_.threads, [&](int t) {
    std::vector<bool> vis(num_markers_);
    for (int k = 0; k < num_markers_; ++k) vis[k] = visible(t, k);
    const double* m = markers.data() + t;  // column-major: coordinate j at m[j * frames]
    Eigen::VectorXd c = SolveOne(m, frames, vis, &stats[t]);
    for (int pass = 0; pass < options_.outlier_passes; ++pass) {
      // Residuals of the visible markers under the current solution.
      const Eigen::VectorXd predicted = marker_mean_ + marker_basis_ * c;
      std::vector<std::pair<double, int>> residuals;
      for (int k = 0; k < num_markers_; ++k) {
        if (!vis[k]) continue;
        double r2 = 0;
        for (int d = 0; d < 3; ++d) {
          const double e = predicted[3 * k + d] - m[(3 * k + d) * frames];
          r2 += e * e;
        }
        residuals.emplace_back(std::sqrt(r2), k);
      }
      if (residuals.size() < 4) break;
      std::vector<double> sorted;
      for (const auto& r : residuals) sorted.push_back(r.first);
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      const double median = sorted[sorted.size() / 2];
      const double threshold = std::max(options_.outlier_min_mm, options_.outlier_mad_factor * 1.4826 * median);
      int dropped = 0;
      for (const auto& r : residuals) {
        if (r.first > threshold) {
          vis[r.second] = false;
          ++dropped;
        }
      }
      if (dropped == 0) break;
      rejected[t] += dropped;
      c = SolveOne(m, frames, vis, &stats[t]);
    }
    for (int k = 0; k < num_markers_; ++k) result.inliers(t, k) = vis[k];
    result.coefficients.row(t) = c.transpose();
  });
  for (int t = 0; t < frames; ++t) result.rejected += rejected[t];
  for (const PseudoInverseSummary& s : stats) {
    result.summary.frames_without_markers += s.frames_without_markers;
    result.summary.cache_hits += s.cache_hits;
    result.summary.cache_misses += s.cache_misses;
    result.summary.cache_evictions += s.cache_evictions;
  }
  return result;
}

Eigen::MatrixX3d PseudoInverse::TargetAt(const Eigen::VectorXd& coefficients,
                                         const std::vector<int>& vertex_ids) const {
  if (coefficients.size() != num_components()) {
    SINEW_THROW_INPUT() << "coefficients: expected " << num_components() << " values, got "
                        << coefficients.size();
  }
  Eigen::MatrixX3d out(vertex_ids.size(), 3);
  for (size_t i = 0; i < vertex_ids.size(); ++i) {
    const int v = vertex_ids[i];
    if (v < 0 || v >= num_vertices()) {
      SINEW_THROW_INPUT() << "vertex_ids[" << i << "]: expected a vertex id in [0, "
                          << num_vertices() << "), got " << v;
    }
    out.row(i) = (prior_.mean.segment<3>(3 * v) +
                  prior_.basis.middleRows<3>(3 * v) * coefficients).transpose();
  }
  return out;
}

Eigen::MatrixXd PseudoInverse::TargetsAt(const Eigen::MatrixXd& coefficients,
                                         const std::vector<int>& vertex_ids) const {
  if (coefficients.cols() != num_components()) {
    SINEW_THROW_INPUT() << "coefficients: expected " << num_components() << " columns, got "
                        << coefficients.cols();
  }
  const int k = static_cast<int>(vertex_ids.size());
  // Gather the subset once, then one product for all frames.
  Eigen::MatrixXd basis_sub(3 * k, num_components());
  Eigen::VectorXd mean_sub(3 * k);
  for (int i = 0; i < k; ++i) {
    const int v = vertex_ids[i];
    if (v < 0 || v >= num_vertices()) {
      SINEW_THROW_INPUT() << "vertex_ids[" << i << "]: expected a vertex id in [0, "
                          << num_vertices() << "), got " << v;
    }
    basis_sub.middleRows<3>(3 * i) = prior_.basis.middleRows<3>(3 * v);
    mean_sub.segment<3>(3 * i) = prior_.mean.segment<3>(3 * v);
  }
  Eigen::MatrixXd out = coefficients * basis_sub.transpose();
  out.rowwise() += mean_sub.transpose();
  return out;
}

Eigen::MatrixX3d PseudoInverse::FullTarget(const Eigen::VectorXd& coefficients) const {
  if (coefficients.size() != num_components()) {
    SINEW_THROW_INPUT() << "coefficients: expected " << num_components() << " values, got "
                        << coefficients.size();
  }
  const Eigen::VectorXd x = prior_.mean + prior_.basis * coefficients;
  Eigen::MatrixX3d out(num_vertices(), 3);
  for (int v = 0; v < num_vertices(); ++v) out.row(v) = x.segment<3>(3 * v).transpose();
  return out;
}

Eigen::VectorXd PseudoInverse::MarkersFor(const Eigen::VectorXd& coefficients) const {
  if (coefficients.size() != num_components()) {
    SINEW_THROW_INPUT() << "coefficients: expected " << num_components() << " values, got "
                        << coefficients.size();
  }
  return marker_mean_ + marker_basis_ * coefficients;
}

PseudoInverseSummary PseudoInverse::cache_stats() const { return cache_->total(); }
int PseudoInverse::cache_size() const { return cache_->size(); }

}  // namespace sinew
