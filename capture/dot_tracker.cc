#include "capture/dot_tracker.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <queue>

#include "core/error.h"
#include "core/logging.h"
#include "core/progress.h"

namespace sinew {
namespace {

bool Positive(double v) { return std::isfinite(v) && v > 0; }

// 8-bit image for Lucas–Kanade; a square-root tone curve keeps the dark dots' edges steep.
cv::Mat ToLkImage(const cv::Mat& gray) {
  cv::Mat clamped = cv::min(cv::max(gray, 0.0), 1.0), root, out;
  cv::sqrt(clamped, root);
  root.convertTo(out, CV_8U, 255.0);
  return out;
}

double WeightedMedian(std::vector<std::pair<double, double>>* values) {
  std::sort(values->begin(), values->end());
  double total = 0;
  for (const auto& v : *values) total += v.second;
  double acc = 0;
  for (const auto& v : *values) {
    acc += v.second;
    if (acc >= 0.5 * total) return v.first;
  }
  return values->back().first;
}

// Union-find over the nodes of the gating graph.
int FindRoot(std::vector<int>* parent, int i) {
  while ((*parent)[i] != i) {
    (*parent)[i] = (*parent)[(*parent)[i]];
    i = (*parent)[i];
  }
  return i;
}

using AllowedFn = std::function<bool(int prediction, int detection)>;

std::vector<int> GatedAssignmentImpl(const std::vector<Eigen::Vector2d>& predicted,
                                     const std::vector<bool>& active,
                                     const std::vector<double>& gate_px,
                                     const std::vector<Eigen::Vector2d>& detections,
                                     const AllowedFn& allowed) {
  const int n = int(predicted.size()), m = int(detections.size());
  SINEW_CHECK_EQ(int(active.size()), n);
  SINEW_CHECK_EQ(int(gate_px.size()), n);
  struct Edge {
    int row, col;
    double cost;
  };
  std::vector<Edge> edges;
  std::vector<int> parent(n + m);
  std::iota(parent.begin(), parent.end(), 0);
  for (int i = 0; i < n; ++i) {
    if (!active[i]) continue;
    const double g2 = gate_px[i] * gate_px[i];
    for (int j = 0; j < m; ++j) {
      const double d2 = (detections[j] - predicted[i]).squaredNorm();
      if (d2 > g2 || (allowed && !allowed(i, j))) continue;
      edges.push_back({i, j, d2});
      const int a = FindRoot(&parent, i), b = FindRoot(&parent, n + j);
      if (a != b) parent[a] = b;
    }
  }
  std::vector<int> result(n, -1);
  // Group rows and columns by component.
  std::vector<int> component(n + m, -1), row_index(n, -1), col_index(m, -1);
  std::vector<std::vector<int>> rows, cols;
  std::vector<std::vector<Edge>> comp_edges;
  for (const Edge& e : edges) {
    const int root = FindRoot(&parent, e.row);
    if (component[root] < 0) {
      component[root] = int(rows.size());
      rows.emplace_back();
      cols.emplace_back();
      comp_edges.emplace_back();
    }
    const int c = component[root];
    if (row_index[e.row] < 0) {
      row_index[e.row] = int(rows[c].size());
      rows[c].push_back(e.row);
    }
    if (col_index[e.col] < 0) {
      col_index[e.col] = int(cols[c].size());
      cols[c].push_back(e.col);
    }
    comp_edges[c].push_back(e);
  }
  for (size_t c = 0; c < rows.size(); ++c) {
    const int k = int(rows[c].size()), l = int(cols[c].size());
    if (k == 1 && l == 1) {
      result[rows[c][0]] = cols[c][0];
      continue;
    }
    // Rows: predictions. Columns: detections, then one "unassigned" column per row costing
    // gate^2 (forbidden pairs cost more than any feasible total).
    double big = 1.0;
    for (int r = 0; r < k; ++r) big += gate_px[rows[c][r]] * gate_px[rows[c][r]];
    big *= 4.0;
    Eigen::MatrixXd cost = Eigen::MatrixXd::Constant(k, l + k, big);
    for (int r = 0; r < k; ++r) cost(r, l + r) = gate_px[rows[c][r]] * gate_px[rows[c][r]];
    for (const Edge& e : comp_edges[c]) cost(row_index[e.row], col_index[e.col]) = e.cost;
    const std::vector<int> a = SolveAssignment(cost);
    for (int r = 0; r < k; ++r) {
      if (a[r] >= 0 && a[r] < l && cost(r, a[r]) < big) result[rows[c][r]] = cols[c][a[r]];
    }
  }
  return result;
}

// Row-minimal assignment for rows <= cols (1-based potentials, shortest augmenting paths).
std::vector<int> SolveAssignmentRowsLeCols(const Eigen::MatrixXd& a) {
  const int n = int(a.rows()), m = int(a.cols());
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);  // p[j]: row matched to column j (0 = none)
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<bool> used(m + 1, false);
    do {
      used[j0] = true;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = a(i0 - 1, j - 1) - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    // Augment along the path back to the virtual column 0.
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> result(n, -1);
  for (int j = 1; j <= m; ++j) {
    if (p[j] > 0) result[p[j] - 1] = j - 1;
  }
  return result;
}

// Cuts a blob (CV_8U mask) at its necks: the watershed of its distance transform, seeded at the
// local maxima at least kMinPeak inside (none inside a stronger one's disc); then, by decreasing
// crossing (the largest distance on two pieces' common border), two groups of pieces merge
// unless the crossing is below kNeck times the lower of their peaks (a neck). Returns the number
// of pieces and their ids (CV_32S, 1..n, 0 outside the blob).
int SplitAtNecks(const cv::Mat& blob, cv::Mat* pieces) {
  constexpr double kNeck = 0.6;
  constexpr float kMinPeak = 1.9f;
  cv::Mat padded;
  cv::copyMakeBorder(blob, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
  cv::Mat dt_padded;
  cv::distanceTransform(padded, dt_padded, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const cv::Mat dt = dt_padded(cv::Rect(1, 1, blob.cols, blob.rows));
  cv::Mat grown;
  cv::dilate(dt, grown, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  std::vector<std::pair<float, cv::Point>> peaks;
  for (int y = 0; y < dt.rows; ++y) {
    for (int x = 0; x < dt.cols; ++x) {
      const float d = dt.at<float>(y, x);
      if (d >= kMinPeak && d >= grown.at<float>(y, x)) peaks.push_back({d, cv::Point(x, y)});
    }
  }
  std::sort(peaks.begin(), peaks.end(), [](const auto& a, const auto& b) {
    if (a.first != b.first) return a.first > b.first;
    return a.second.y != b.second.y ? a.second.y < b.second.y : a.second.x < b.second.x;
  });
  std::vector<std::pair<float, cv::Point>> seeds;
  for (const auto& p : peaks) {
    bool inside = false;
    for (const auto& q : seeds) {
      inside = inside || std::hypot(p.second.x - q.second.x, p.second.y - q.second.y) <= q.first;
    }
    if (!inside) seeds.push_back(p);
  }
  *pieces = cv::Mat(blob.size(), CV_32S, cv::Scalar(0));
  if (seeds.size() < 2) {
    pieces->setTo(1, blob);
    return 1;
  }
  // Priority flood from the seeds, largest distance first.
  using Item = std::tuple<float, int, int, int>;  // distance, -y, -x, seed
  std::priority_queue<Item> queue;
  for (size_t i = 0; i < seeds.size(); ++i) {
    queue.push({seeds[i].first, -seeds[i].second.y, -seeds[i].second.x, int(i)});
  }
  cv::Mat& id = *pieces;
  while (!queue.empty()) {
    const auto [d, ny, nx, seed] = queue.top();
    queue.pop();
    const int y = -ny, x = -nx;
    if (id.at<int>(y, x) != 0) continue;
    id.at<int>(y, x) = seed + 1;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int yy = y + dy, xx = x + dx;
        if (yy < 0 || xx < 0 || yy >= dt.rows || xx >= dt.cols) continue;
        if (!blob.at<uint8_t>(yy, xx) || id.at<int>(yy, xx) != 0) continue;
        queue.push({dt.at<float>(yy, xx), -yy, -xx, seed});
      }
    }
  }
  const int n = int(seeds.size());
  Eigen::MatrixXd crossing = Eigen::MatrixXd::Zero(n, n);
  for (int y = 0; y < dt.rows; ++y) {
    for (int x = 0; x < dt.cols; ++x) {
      const int a = id.at<int>(y, x) - 1;
      if (a < 0) continue;
      for (const auto& [dy, dx] : {std::pair{0, 1}, {1, -1}, {1, 0}, {1, 1}}) {
        const int yy = y + dy, xx = x + dx;
        if (yy >= dt.rows || xx < 0 || xx >= dt.cols) continue;
        const int b = id.at<int>(yy, xx) - 1;
        if (b < 0 || b == a) continue;
        const double c = std::min(dt.at<float>(y, x), dt.at<float>(yy, xx));
        crossing(a, b) = crossing(b, a) = std::max(crossing(a, b), c);
      }
    }
  }
  std::vector<std::tuple<double, int, int>> edges;
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      if (crossing(a, b) > 0) edges.push_back({crossing(a, b), a, b});
    }
  }
  std::sort(edges.begin(), edges.end(),
            [](const auto& x, const auto& y) { return std::get<0>(x) > std::get<0>(y); });
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<double> peak(n);
  for (int a = 0; a < n; ++a) peak[a] = seeds[a].first;
  for (const auto& [c, a, b] : edges) {
    const int ra = FindRoot(&parent, a), rb = FindRoot(&parent, b);
    if (ra == rb || c <= kNeck * std::min(peak[ra], peak[rb])) continue;
    parent[rb] = ra;
    peak[ra] = std::max(peak[ra], peak[rb]);
  }
  std::vector<int> group(n, -1);
  int groups = 0;
  for (int a = 0; a < n; ++a) {
    const int root = FindRoot(&parent, a);
    if (group[root] < 0) group[root] = ++groups;
    group[a] = group[root];
  }
  for (int y = 0; y < dt.rows; ++y) {
    for (int x = 0; x < dt.cols; ++x) {
      int& v = id.at<int>(y, x);
      if (v > 0) v = group[v - 1];
    }
  }
  return groups;
}

// A dot with a thin dark line attached (a crease, a lid or nostril edge) that no neck separates:
// the opening of the blob (CV_8U mask) by a disc of half its largest inscribed radius (whole
// pixels, rounded down) keeps the dot and drops the line. True, with `core` the opening's largest
// connected part, when that removes at least a fifth of the blob.
bool TrimThinParts(const cv::Mat& blob, cv::Mat* core) {
  cv::Mat padded;
  cv::copyMakeBorder(blob, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
  cv::Mat dt;
  cv::distanceTransform(padded, dt, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  double max_dt = 0;
  cv::minMaxLoc(dt, nullptr, &max_dt);
  // Rounded down: a sliver (under 2 px inside) is all "line", and is left whole.
  const int rho = int(std::floor(0.5 * max_dt));
  if (rho < 1) return false;
  const cv::Mat disc =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * rho + 1, 2 * rho + 1));
  cv::Mat opened;
  cv::morphologyEx(padded, opened, cv::MORPH_OPEN, disc);
  opened = opened(cv::Rect(1, 1, blob.cols, blob.rows)) & blob;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(opened, labels, stats, centroids, 8, CV_32S);
  int best = 0, best_area = 0;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) > best_area) {
      best_area = stats.at<int>(i, cv::CC_STAT_AREA);
      best = i;
    }
  }
  const int area = cv::countNonZero(blob);
  if (best == 0 || best_area > 0.8 * area) return false;
  *core = labels == best;
  return true;
}

}  // namespace

cv::Mat PlateGray(const cv::Mat& image) {
  cv::Mat gray;
  if (image.type() == CV_32FC1) return image;
  if (image.type() == CV_8UC1) {
    image.convertTo(gray, CV_32F, 1.0 / 255.0);
  } else if (image.type() == CV_32FC3) {
    cv::transform(image, gray, cv::Matx13f(1.f / 3, 1.f / 3, 1.f / 3));
  } else {
    SINEW_THROW_INPUT() << "DetectDots: expected a CV_32FC1, CV_32FC3 or CV_8UC1 image, got type "
                        << image.type();
  }
  return gray;
}

int DotBackgroundHalfWidth(double max_radius_px) { return int(std::ceil(max_radius_px)) + 1; }

cv::Mat DotBackground(const cv::Mat& gray, double max_radius_px) {
  const int k = 2 * DotBackgroundHalfWidth(max_radius_px) + 1;
  cv::Mat background;
  cv::morphologyEx(gray, background, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  return background;
}

void DotDetectionOptions::Check() const {
  if (!Positive(min_radius_px)) {
    SINEW_THROW_INPUT() << "DotDetectionOptions.min_radius_px: expected a positive number, got "
                        << min_radius_px;
  }
  if (!(max_radius_px >= min_radius_px) || !std::isfinite(max_radius_px) || max_radius_px > 200) {
    SINEW_THROW_INPUT() << "DotDetectionOptions.max_radius_px: expected min_radius_px.."
                        << "200, got " << max_radius_px;
  }
  if (!(min_contrast >= 0 && min_contrast < 1)) {
    SINEW_THROW_INPUT() << "DotDetectionOptions.min_contrast: expected [0, 1), got " << min_contrast;
  }
  if (!(relative_contrast >= 0 && relative_contrast < 1)) {
    SINEW_THROW_INPUT() << "DotDetectionOptions.relative_contrast: expected [0, 1), got "
                        << relative_contrast;
  }
  if (!(min_axis_ratio >= 0 && min_axis_ratio <= 1)) {
    SINEW_THROW_INPUT() << "DotDetectionOptions.min_axis_ratio: expected [0, 1], got "
                        << min_axis_ratio;
  }
  if (rim_px < 0 || rim_px > 10) {
    SINEW_THROW_INPUT() << "DotDetectionOptions.rim_px: expected 0..10, got " << rim_px;
  }
}

std::vector<Dot> DetectDots(const DotDetectionOptions& options, const cv::Mat& image) {
  options.Check();
  if (image.empty()) SINEW_THROW_INPUT() << "DetectDots: empty image";
  const cv::Mat gray = PlateGray(image);
  const cv::Mat background = DotBackground(gray, options.max_radius_px);
  const cv::Mat dark = background - gray;
  const double max_area = 4.0 * M_PI * options.max_radius_px * options.max_radius_px;
  const double min_area = 0.25 * M_PI * options.min_radius_px * options.min_radius_px;
  const int r = options.rim_px;
  const cv::Rect image_rect(0, 0, gray.cols, gray.rows);
  std::vector<Dot> dots;

  // Measures the blob `own` (CV_8U mask over `window`): core level and contrast, then the
  // coverage-weighted moments over the blob and its rim, leaving out pixels where `other` is set
  // (other blobs). Returns false when it fails the gates.
  const auto measure = [&](const cv::Rect& window, const cv::Mat& own, const cv::Mat& other,
                           Dot* out) {
    cv::Mat near;
    if (r > 0) {
      cv::dilate(own, near, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)));
    } else {
      near = own;
    }
    // Dot level: mean value of the blob's core (darkness >= 70% of its maximum).
    double max_dark = 0;
    for (int y = 0; y < window.height; ++y) {
      for (int x = 0; x < window.width; ++x) {
        if (own.at<uint8_t>(y, x)) {
          max_dark = std::max(max_dark, double(dark.at<float>(window.y + y, window.x + x)));
        }
      }
    }
    double core_sum = 0, core_bg = 0;
    int core_n = 0;
    for (int y = 0; y < window.height; ++y) {
      for (int x = 0; x < window.width; ++x) {
        if (!own.at<uint8_t>(y, x)) continue;
        const double d = dark.at<float>(window.y + y, window.x + x);
        if (d >= 0.7 * max_dark) {
          core_sum += gray.at<float>(window.y + y, window.x + x);
          core_bg += background.at<float>(window.y + y, window.x + x);
          ++core_n;
        }
      }
    }
    if (core_n == 0) return false;
    const double level = core_sum / core_n;
    const double contrast = core_bg / core_n - level;
    if (!(contrast >= options.min_contrast) || contrast <= 0) return false;
    // Coverage-weighted moments.
    double s = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    for (int y = 0; y < window.height; ++y) {
      for (int x = 0; x < window.width; ++x) {
        if (!near.at<uint8_t>(y, x) || other.at<uint8_t>(y, x)) continue;
        const int gx = window.x + x, gy = window.y + y;
        const double b = background.at<float>(gy, gx);
        const double denom = std::max(1e-6, b - level);
        const double cov = std::clamp((b - gray.at<float>(gy, gx)) / denom, 0.0, 1.0);
        if (cov <= 0) continue;
        s += cov;
        sx += cov * gx;
        sy += cov * gy;
        sxx += cov * double(gx) * gx;
        syy += cov * double(gy) * gy;
        sxy += cov * double(gx) * gy;
      }
    }
    if (s <= 0) return false;
    Dot dot;
    dot.center_px = Eigen::Vector2d(sx / s, sy / s);
    Eigen::Matrix2d cov2;
    cov2(0, 0) = sxx / s - dot.center_px.x() * dot.center_px.x();
    cov2(1, 1) = syy / s - dot.center_px.y() * dot.center_px.y();
    cov2(0, 1) = cov2(1, 0) = sxy / s - dot.center_px.x() * dot.center_px.y();
    const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov2).eigenvalues();
    dot.axis_ratio = ev[1] > 0 ? std::sqrt(std::max(0.0, ev[0]) / ev[1]) : 0.0;
    dot.radius_px = std::sqrt(s / M_PI);
    dot.contrast = contrast;
    if (dot.radius_px < options.min_radius_px || dot.radius_px > options.max_radius_px)
      return false;
    if (dot.axis_ratio < options.min_axis_ratio) return false;
    *out = dot;
    return true;
  };
  // Whether c lies inside one of the first `count` dots (pieces aside) of another blob.
  const auto near_accepted = [&](const Eigen::Vector2d& c, size_t count, int blob = -1) {
    for (size_t k = 0; k < count; ++k) {
      if (dots[k].piece || (blob >= 0 && dots[k].blob == blob)) continue;
      if ((dots[k].center_px - c).norm() < dots[k].radius_px + 1.0) return true;
    }
    return false;
  };

  // Thresholds from loose to strict: a dot merged with a dark neighbour (iris, lid crease) at a
  // loose level separates at a stricter one. A blob is kept at the first level where it passes
  // the gates; later levels skip blobs whose centre is inside an accepted dot.
  int blobs = 0;  // Dot::blob ids
  std::vector<double> levels = {options.relative_contrast};
  for (double l : {0.55, 0.75}) {
    if (l > options.relative_contrast) levels.push_back(l);
  }
  for (const double level_fraction : levels) {
    const cv::Mat threshold = cv::max(background * level_fraction, options.min_contrast);
    const cv::Mat mask = dark > threshold;  // CV_8U, 255 where dark enough
    cv::Mat labels, stats, centroids;
    const int count = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    const size_t accepted_before = dots.size();
    for (int c = 1; c < count; ++c) {
      const Eigen::Vector2d cc(centroids.at<double>(c, 0), centroids.at<double>(c, 1));
      if (near_accepted(cc, accepted_before)) continue;
      const int area = stats.at<int>(c, cv::CC_STAT_AREA);
      if (area < min_area || area > max_area) continue;
      const int x0 = stats.at<int>(c, cv::CC_STAT_LEFT), y0 = stats.at<int>(c, cv::CC_STAT_TOP);
      const int w = stats.at<int>(c, cv::CC_STAT_WIDTH), h = stats.at<int>(c, cv::CC_STAT_HEIGHT);
      if (x0 == 0 || y0 == 0 || x0 + w == gray.cols || y0 + h == gray.rows) continue;
      // Window with the rim; pixels of other blobs are excluded.
      const cv::Rect window = cv::Rect(x0 - r, y0 - r, w + 2 * r, h + 2 * r) & image_rect;
      const cv::Mat own = labels(window) == c;
      const cv::Mat other = (labels(window) != c) & (labels(window) != 0);
      // A dot joined by a neck to a dark neighbour (an eye corner, a nostril, another dot) does
      // not separate at any level: with split_merged, such blobs are also cut at their necks and
      // each piece measured (the other pieces left out of its rim) and listed beside the whole.
      if (options.split_merged && area >= 2 * min_area) {
        cv::Mat pieces;
        const int num_pieces = SplitAtNecks(own, &pieces);
        for (int i = 1; num_pieces >= 2 && i <= num_pieces; ++i) {
          const cv::Mat piece = pieces == i;
          Dot dot;
          if (measure(window, piece, other | (own & ~piece), &dot)) {
            dot.piece = true;
            dot.blob = blobs;
            dots.push_back(dot);
          }
        }
        for (int i = 1; i <= num_pieces; ++i) {
          const cv::Mat piece = num_pieces >= 2 ? cv::Mat(pieces == i) : own;
          cv::Mat core;
          if (!TrimThinParts(piece, &core)) continue;
          Dot dot;
          if (measure(window, core, other | (own & ~core), &dot)) {
            dot.piece = true;
            dot.blob = blobs;
            dots.push_back(dot);
          }
        }
      }
      Dot dot;
      if (measure(window, own, other, &dot)) {
        dot.blob = blobs;
        dots.push_back(dot);
      }
      ++blobs;
    }
  }

  // Pieces where a stricter level separated a dot are superseded by it.
  if (options.split_merged) {
    std::vector<Dot> kept;
    for (const Dot& d : dots) {
      if (!d.piece || !near_accepted(d.center_px, dots.size(), d.blob)) kept.push_back(d);
    }
    dots = std::move(kept);
  }
  std::sort(dots.begin(), dots.end(), [](const Dot& a, const Dot& b) {
    return a.center_px.y() != b.center_px.y() ? a.center_px.y() < b.center_px.y()
                                              : a.center_px.x() < b.center_px.x();
  });
  return dots;
}

std::vector<int> SolveAssignment(const Eigen::MatrixXd& cost) {
  SINEW_CHECK(cost.allFinite()) << "SolveAssignment: costs must be finite";
  if (cost.rows() == 0 || cost.cols() == 0) return std::vector<int>(cost.rows(), -1);
  if (cost.rows() <= cost.cols()) return SolveAssignmentRowsLeCols(cost);
  const std::vector<int> by_col = SolveAssignmentRowsLeCols(cost.transpose());
  std::vector<int> result(cost.rows(), -1);
  for (int j = 0; j < int(by_col.size()); ++j) {
    if (by_col[j] >= 0) result[by_col[j]] = j;
  }
  return result;
}

std::vector<int> GatedAssignment(const std::vector<Eigen::Vector2d>& predicted_px,
                                 const std::vector<bool>& active,
                                 const std::vector<double>& gate_px,
                                 const std::vector<Eigen::Vector2d>& detections_px) {
  return GatedAssignmentImpl(predicted_px, active, gate_px, detections_px, nullptr);
}

Eigen::MatrixXd SurfaceDistances(const TriMesh& mesh,
                                 const std::vector<SurfacePoint>& points,
                                 double reach_mm) {
  const int V = int(mesh.vertices.rows());
  const int P = int(points.size());
  // Vertex adjacency with edge lengths.
  std::vector<std::vector<std::pair<int, double>>> adjacency(V);
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      const double d = (mesh.vertices.row(a) - mesh.vertices.row(b)).norm();
      adjacency[a].push_back({b, d});
      adjacency[b].push_back({a, d});
    }
  }
  Eigen::MatrixX3d position(P, 3);
  for (int p = 0; p < P; ++p) {
    SINEW_CHECK(points[p].triangle >= 0 && points[p].triangle < mesh.faces.rows()) << "point " << p;
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k)
      x += points[p].barycentric[k] *
           mesh.vertices.row(mesh.faces(points[p].triangle, k)).transpose();
    position.row(p) = x.transpose();
  }
  // Points on each vertex's triangles, to read distances off the vertices.
  std::vector<std::vector<int>> points_at(V);
  for (int p = 0; p < P; ++p) {
    for (int k = 0; k < 3; ++k) points_at[mesh.faces(points[p].triangle, k)].push_back(p);
  }
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd out = Eigen::MatrixXd::Constant(P, P, inf);
  std::vector<double> dist(V, inf);
  std::vector<int> touched;
  using Item = std::pair<double, int>;
  for (int p = 0; p < P; ++p) {
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.faces(points[p].triangle, k);
      const double d = (mesh.vertices.row(v) - position.row(p)).norm();
      if (d < dist[v]) {
        if (dist[v] == inf) touched.push_back(v);
        dist[v] = d;
        queue.push({d, v});
      }
    }
    while (!queue.empty()) {
      const auto [d, v] = queue.top();
      queue.pop();
      if (d > dist[v]) continue;
      for (int q : points_at[v]) {
        const double e = d + (mesh.vertices.row(v) - position.row(q)).norm();
        if (e < out(p, q)) out(p, q) = e;
      }
      for (const auto& [w, length] : adjacency[v]) {
        const double e = d + length;
        if (e > reach_mm || e >= dist[w]) continue;
        if (dist[w] == inf) touched.push_back(w);
        dist[w] = e;
        queue.push({e, w});
      }
    }
    for (int v : touched) dist[v] = inf;
    touched.clear();
    // Points on the same triangle see each other in a straight line.
    for (int q = 0; q < P; ++q) {
      if (points[q].triangle == points[p].triangle)
        out(p, q) = (position.row(p) - position.row(q)).norm();
    }
    out(p, p) = 0.0;
  }
  // Symmetric (the two searches differ only by how the end segments join the mesh).
  for (int p = 0; p < P; ++p) {
    for (int q = p + 1; q < P; ++q) {
      const double d = std::min(out(p, q), out(q, p));
      out(p, q) = out(q, p) = d > reach_mm ? inf : d;
    }
  }
  return out;
}

MarkerPrior MakeMarkerPrior(const MarkerLayout& layout, const TriMesh& neutral, double reach_mm) {
  MarkerPrior prior;
  prior.names = layout.Names();
  prior.position_in_head = layout.Evaluate(neutral.vertices, neutral.faces);
  const Eigen::MatrixX3d normals = VertexNormals(neutral.vertices, neutral.faces);
  prior.normal_in_head.resize(layout.size(), 3);
  std::vector<SurfacePoint> surface;
  for (int i = 0; i < layout.size(); ++i) {
    const SurfacePoint& sp = layout.markers[i].surface;
    surface.push_back(sp);
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      n += sp.barycentric[k] * normals.row(neutral.faces(sp.triangle, k)).transpose();
    }
    prior.normal_in_head.row(i) = n.normalized().transpose();
  }
  if (reach_mm > 0) prior.surface_distance_mm = SurfaceDistances(neutral, surface, reach_mm);
  return prior;
}

void DotTrackerOptions::Check() const {
  detection.Check();
  auto positive = [](const char* name, double v) {
    if (!Positive(v)) {
      SINEW_THROW_INPUT() << "DotTrackerOptions." << name << ": expected a positive number, got " << v;
    }
  };
  positive("dot_radius_mm", dot_radius_mm);
  positive("min_size_factor", min_size_factor);
  positive("foreshortened_min_radius_px", foreshortened_min_radius_px);
  if (!(foreshortened_min_axis_ratio >= 0 && foreshortened_min_axis_ratio <= 1)) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.foreshortened_min_axis_ratio: expected [0, 1], got "
                        << foreshortened_min_axis_ratio;
  }
  positive("initial_gate_mm", initial_gate_mm);
  positive("label_gate_mm", label_gate_mm);
  positive("field_sigma_mm", field_sigma_mm);
  positive("reacquire_gate_mm", reacquire_gate_mm);
  if (!(isolated_gate_mm >= 0 && std::isfinite(isolated_gate_mm))) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.isolated_gate_mm: expected >= 0 (0 = off), got "
                        << isolated_gate_mm;
  }
  if (!(isolated_ratio >= 1 && std::isfinite(isolated_ratio))) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.isolated_ratio: expected a number >= 1, got "
                        << isolated_ratio;
  }
  positive("max_forward_backward_px", max_forward_backward_px);
  positive("snap_radius_px", snap_radius_px);
  if (!(max_size_factor >= min_size_factor) || !std::isfinite(max_size_factor)) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.max_size_factor: expected >= min_size_factor ("
                        << min_size_factor << "), got " << max_size_factor;
  }
  if (!(min_facing >= -1 && min_facing <= 1)) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.min_facing: expected a cosine in [-1, 1], got " << min_facing;
  }
  if (!(image_margin_px >= 0) || !std::isfinite(image_margin_px)) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.image_margin_px: expected >= 0, got " << image_margin_px;
  }
  if (!(initial_gate_mm >= label_gate_mm)) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.initial_gate_mm: expected >= label_gate_mm ("
                        << label_gate_mm << "), got " << initial_gate_mm;
  }
  if (label_rounds < 1 || label_rounds > 50) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.label_rounds: expected 1..50, got " << label_rounds;
  }
  if (lk_window_px < 5 || lk_window_px > 101 || lk_window_px % 2 == 0) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.lk_window_px: expected an odd size 5..101, got "
                        << lk_window_px;
  }
  if (lk_levels < 0 || lk_levels > 8) {
    SINEW_THROW_INPUT() << "DotTrackerOptions.lk_levels: expected 0..8, got " << lk_levels;
  }
}

namespace {

// Per-camera tracking state and the labelling rounds.
class CameraTracker {
 public:
  CameraTracker(const DotTrackerOptions& options,
                const Camera& camera,
                const MarkerPrior& prior,
                const Rigid3d& head_from_rig)
      : options_(options), camera_(camera), prior_(prior) {
    const int M = int(prior.names.size());
    proj_.assign(M, Eigen::Vector2d::Zero());
    px_per_mm_.assign(M, 0.0);
    visible_.assign(M, false);
    facing_.assign(M, 1.0);
    const Rigid3d cam_from_head = camera.cam_from_rig * head_from_rig.Inverse();
    const Eigen::Vector3d camera_in_head = cam_from_head.Inverse().translation;
    for (int m = 0; m < M; ++m) {
      const Eigen::Vector3d x = prior.position_in_head.row(m).transpose();
      const Eigen::Vector3d xc = cam_from_head * x;
      Eigen::Vector2d px;
      if (!camera.ProjectFromCamera(xc, &px)) continue;
      proj_[m] = px;
      px_per_mm_[m] = camera.fx / xc.z();
      bool ok = camera.InImage(px, options.image_margin_px);
      if (ok && prior.normal_in_head.rows() == M) {
        const Eigen::Vector3d n = prior.normal_in_head.row(m).transpose();
        facing_[m] = n.dot((camera_in_head - x).normalized());
        ok = facing_[m] >= options.min_facing;
      }
      visible_[m] = ok;
    }
    // Neighbours in head space within 3 sigma of the widest field, with their squared distance
    // over the skin when the prior has it (the field's weights) and in a straight line (which
    // marker is near in the image).
    const double reach = 6.0 * options.field_sigma_mm;
    const bool surface =
        prior.surface_distance_mm.rows() == M && prior.surface_distance_mm.cols() == M;
    neighbours_.resize(M);
    for (int m = 0; m < M; ++m) {
      for (int n = 0; n < M; ++n) {
        if (n == m) continue;
        const double d2 = (prior.position_in_head.row(m) - prior.position_in_head.row(n)).squaredNorm();
        if (d2 >= reach * reach) continue;
        const double s = surface ? prior.surface_distance_mm(m, n) : std::sqrt(d2);
        neighbours_[m].push_back(
            {n, d2, std::isfinite(s) ? s * s : std::numeric_limits<double>::infinity()});
      }
    }
    last_offset_.assign(M, Eigen::Vector2d::Zero());
    has_offset_.assign(M, false);
    tracked_.assign(M, false);
    position_.assign(M, Eigen::Vector2d::Zero());
    next_prediction_ = proj_;
  }

  // Processes one frame; returns the detection index per marker (-1 = none).
  std::vector<int> Frame(const cv::Mat& gray, bool first, DotTrackerSummary* summary) {
    const int M = int(prior_.names.size());
    // Detection with the gates relaxed for foreshortened dots; each marker then gates the blobs
    // against its own predicted size and shape (ShapeOk).
    // The relaxed pass only adds blobs away from the ordinary ones (a relaxed blob may be a dot
    // merged with a neighbour that the ordinary pass separates at a stricter level).
    {
      // Pieces of blobs cut at a neck go with the relaxed blobs (after ordinary_).
      DotDetectionOptions split = options_.detection;
      split.split_merged = split.split_merged || options_.split_merged_dots;
      dots_ = DetectDots(split, gray);
      std::stable_partition(dots_.begin(), dots_.end(), [](const Dot& d) { return !d.piece; });
    }
    {
      DotDetectionOptions relaxed = options_.detection;
      relaxed.min_radius_px = std::min(relaxed.min_radius_px, options_.foreshortened_min_radius_px);
      relaxed.min_axis_ratio = std::min(relaxed.min_axis_ratio, options_.foreshortened_min_axis_ratio);
      // Stricter darkness: a foreshortened dot still covers most of its core pixels.
      relaxed.relative_contrast = std::max(relaxed.relative_contrast, 0.5);
      relaxed.min_contrast = std::max(relaxed.min_contrast, 2.5 * options_.detection.min_contrast);
      size_t ordinary = 0;
      while (ordinary < dots_.size() && !dots_[ordinary].piece) ++ordinary;
      ordinary_ = int(ordinary);
      relaxed.split_merged = false;
      for (Dot d : DetectDots(relaxed, gray)) {
        bool near = false;
        for (size_t k = 0; k < ordinary && !near; ++k) {
          near = (dots_[k].center_px - d.center_px).norm() < dots_[k].radius_px + d.radius_px + 1.0;
        }
        d.blob = -1;  // ids of another detection run
        if (!near) dots_.push_back(d);
      }
    }
    summary->detections += long(dots_.size());
    // The whole blob of each piece (-1: the whole failed the detection gates).
    whole_.assign(dots_.size(), -1);
    pieces_.assign(dots_.size(), {});
    {
      std::map<int, int> whole_of_blob;
      for (size_t j = 0; j < dots_.size(); ++j) {
        if (!dots_[j].piece && dots_[j].blob >= 0) whole_of_blob[dots_[j].blob] = int(j);
      }
      for (size_t j = 0; j < dots_.size(); ++j) {
        if (!dots_[j].piece) continue;
        const auto it = whole_of_blob.find(dots_[j].blob);
        if (it == whole_of_blob.end()) continue;
        whole_[j] = it->second;
        pieces_[it->second].push_back(int(j));
      }
    }
    std::vector<Eigen::Vector2d> det(dots_.size());
    for (size_t j = 0; j < dots_.size(); ++j) det[j] = dots_[j].center_px;
    const cv::Mat lk = ToLkImage(gray);
    std::vector<int> label(M, -1);
    std::vector<bool> used(dots_.size(), false);

    if (!first) {
      // Lucas–Kanade forward and backward, then snapping onto the detections.
      std::vector<int> ids;
      std::vector<cv::Point2f> prev_pts, next_pts, back_pts;
      for (int m = 0; m < M; ++m) {
        if (!tracked_[m]) continue;
        ids.push_back(m);
        prev_pts.emplace_back(float(position_[m].x()), float(position_[m].y()));
      }
      if (!ids.empty()) {
        std::vector<uint8_t> status, back_status;
        std::vector<float> error;
        const cv::Size window(options_.lk_window_px, options_.lk_window_px);
        const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
        cv::calcOpticalFlowPyrLK(prev_lk_, lk, prev_pts, next_pts, status, error, window,
                                 options_.lk_levels, criteria);
        back_pts = prev_pts;
        cv::calcOpticalFlowPyrLK(lk, prev_lk_, next_pts, back_pts, back_status, error, window,
                                 options_.lk_levels, criteria);
        std::vector<Eigen::Vector2d> predicted(ids.size());
        std::vector<bool> active(ids.size());
        std::vector<double> gate(ids.size(), options_.snap_radius_px);
        for (size_t i = 0; i < ids.size(); ++i) {
          predicted[i] = Eigen::Vector2d(next_pts[i].x, next_pts[i].y);
          const double fb = std::hypot(back_pts[i].x - prev_pts[i].x, back_pts[i].y - prev_pts[i].y);
          active[i] = status[i] && back_status[i] && fb <= options_.max_forward_backward_px &&
                      predicted[i].allFinite() && camera_.InImage(predicted[i]);
          if (active[i]) next_prediction_[ids[i]] = predicted[i];
        }
        // Where the layout is compressed (foreshortening), the snap gate is at most half the
        // distance to the nearest other predicted marker, so a track whose dot vanishes does not
        // take a neighbour's dot.
        for (size_t i = 0; i < ids.size(); ++i) {
          if (active[i]) gate[i] = std::min(gate[i], 0.5 * NearestPrediction(ids[i], predicted[i]));
        }
        const std::vector<int> a = GatedAssignmentImpl(
            predicted, active, gate, det, [&](int i, int j) { return SizeOk(ids[i], j); });
        for (size_t i = 0; i < ids.size(); ++i) {
          if (a[i] >= 0) {
            label[ids[i]] = a[i];
            used[a[i]] = true;
            ++summary->tracked;
          } else {
            ++summary->dropped;
          }
        }
      }
    }

    // Labelling of every predicted marker that is not carried by LK.
    std::vector<int> candidates;
    for (int m = 0; m < M; ++m) {
      if (label[m] < 0 && visible_[m]) candidates.push_back(m);
    }
    if (!candidates.empty()) {
      const int rounds = first ? options_.label_rounds : 2;
      for (int r = 0; r < rounds; ++r) {
        const double t = rounds > 1 ? double(r) / (rounds - 1) : 1.0;
        const double gate_mm =
            first ? options_.initial_gate_mm * std::pow(options_.label_gate_mm / options_.initial_gate_mm, t)
                  : options_.reacquire_gate_mm;
        const double sigma_mm = first ? options_.field_sigma_mm * (2.0 - t) : options_.field_sigma_mm;
        std::vector<Eigen::Vector2d> predicted(candidates.size());
        std::vector<bool> active(candidates.size(), true);
        std::vector<double> gate(candidates.size());
        for (size_t i = 0; i < candidates.size(); ++i) {
          const int m = candidates[i];
          predicted[i] = proj_[m] + Field(m, label, sigma_mm);
          gate[i] = gate_mm * px_per_mm_[m];
          if (!first) gate[i] = std::min(gate[i], 0.5 * NearestPrediction(m, predicted[i]));
        }
        // Detections taken by tracked markers are unavailable.
        // Blobs of the relaxed pass only in the last round, with the narrowest gate (in the wide
        // rounds they shift whole rows of labels along a lip line).
        const bool last = r == rounds - 1;
        const std::vector<int> a = GatedAssignmentImpl(predicted, active, gate, det, [&](int i, int j) {
          return !used[j] && (last || j < ordinary_) && SizeOk(candidates[i], j);
        });
        for (size_t i = 0; i < candidates.size(); ++i) label[candidates[i]] = a[i];
      }
      if (first && options_.isolated_gate_mm > 0)
        IsolatedMatches(candidates, TakenDetections(label, used), &label);
      for (int m : candidates) {
        if (label[m] < 0) continue;
        if (first) {
          ++summary->labelled_first_frame;
        } else {
          ++summary->reacquired;
        }
      }
    }

    for (int m = 0; m < M; ++m) {
      tracked_[m] = label[m] >= 0;
      if (tracked_[m]) {
        position_[m] = det[label[m]];
        last_offset_[m] = position_[m] - proj_[m];
        has_offset_[m] = true;
      }
    }
    // Predictions for the next frame's gates: the position of the labelled markers (replaced by
    // their LK prediction), the neighbour field for the others.
    for (int m = 0; m < M; ++m) {
      next_prediction_[m] = tracked_[m] ? position_[m] : proj_[m] + Field(m, label, options_.field_sigma_mm);
    }
    prev_lk_ = lk;
    return label;
  }

  const std::vector<Dot>& dots() const { return dots_; }

 private:
  // Detections taken: by the markers LK carried (`used`) or labelled so far.
  std::vector<bool> TakenDetections(const std::vector<int>& label,
                                    const std::vector<bool>& used) const {
    std::vector<bool> taken = used;
    for (int j : label) {
      if (j >= 0) taken[j] = true;
    }
    return taken;
  }

  // Unambiguous matches beyond the labelling gate (first frame): a marker the gated rounds left
  // unlabelled takes a free detection within isolated_gate_mm of its prediction when each is
  // clearly the other's nearest: the next free detection is isolated_ratio times farther from the
  // prediction, and the next unlabelled prediction isolated_ratio times farther from the detection.
  void IsolatedMatches(const std::vector<int>& candidates,
                       std::vector<bool> taken,
                       std::vector<int>* labels) const {
    std::vector<int>& label = *labels;
    std::vector<int> open;
    std::vector<Eigen::Vector2d> predicted;
    for (int m : candidates) {
      if (label[m] >= 0) continue;
      open.push_back(m);
      predicted.push_back(proj_[m] + Field(m, label, options_.field_sigma_mm));
    }
    const double ratio = options_.isolated_ratio;
    for (size_t i = 0; i < open.size(); ++i) {
      const int m = open[i];
      int best = -1;
      double d1 = std::numeric_limits<double>::infinity(), d2 = d1;
      for (size_t j = 0; j < dots_.size(); ++j) {
        if (taken[j]) continue;
        const double d = (dots_[j].center_px - predicted[i]).norm();
        if (d < d1) {
          d2 = d1;
          d1 = d;
          best = int(j);
        } else if (d < d2) {
          d2 = d;
        }
      }
      if (best < 0 || d1 > options_.isolated_gate_mm * px_per_mm_[m] || d2 < ratio * d1 ||
          !SizeOk(m, best))
        continue;
      bool clear = true;
      for (size_t k = 0; k < open.size() && clear; ++k) {
        if (k != i && label[open[k]] < 0)
          clear = (dots_[best].center_px - predicted[k]).norm() >= ratio * d1;
      }
      if (!clear) continue;
      label[m] = best;
      taken[best] = true;
    }
  }

  // Distance from p (marker m's prediction) to the nearest prediction of another visible marker
  // among its head-space neighbours.
  double NearestPrediction(int m, const Eigen::Vector2d& p) const {
    double best = std::numeric_limits<double>::infinity();
    for (const Neighbour& nb : neighbours_[m]) {
      if (visible_[nb.index]) best = std::min(best, (next_prediction_[nb.index] - p).norm());
    }
    return best;
  }

  // Size and shape of blob j against marker m's predicted dot: a disc of radius R seen at a
  // facing cosine c is an ellipse of equivalent radius R sqrt(c) and axis ratio ~c (widened by
  // the pixel footprint). Expressions turn the skin, so the facing is taken with a margin.
  // A blob cut at a neck offers its whole and its pieces: the whole competes with its pieces, and
  // each piece with the whole only, for the one nearest the marker's predicted dot size among
  // those of an acceptable size and shape (two pieces may be two dots).
  bool SizeOk(int m, int j) const {
    if (!ShapeOk(m, j)) return false;
    const int whole = dots_[j].piece ? whole_[j] : int(j);
    if (whole < 0 || pieces_[whole].empty()) return true;
    const double e = SizeError(m, j);
    if (j != whole) return !(ShapeOk(m, whole) && SizeError(m, whole) <= e);
    for (int k : pieces_[whole]) {
      if (ShapeOk(m, k) && SizeError(m, k) < e) return false;
    }
    return true;
  }
  // |log| of blob j's radius over marker m's predicted radius R sqrt(facing).
  double SizeError(int m, int j) const {
    if (px_per_mm_[m] <= 0) return 0.0;
    const double predicted =
        options_.dot_radius_mm * px_per_mm_[m] * std::sqrt(std::clamp(facing_[m], 0.05, 1.0));
    return std::abs(std::log(dots_[j].radius_px / predicted));
  }
  bool ShapeOk(int m, int j) const {
    if (px_per_mm_[m] <= 0) return true;
    const Dot& d = dots_[j];
    const DotDetectionOptions& det = options_.detection;
    const double R = options_.dot_radius_mm * px_per_mm_[m];
    const double c = std::clamp(facing_[m], 0.05, 1.0);
    const double c_lo = std::max(0.05, c - 0.25), c_hi = std::min(1.0, c + 0.35);
    const double r = d.radius_px;
    if (r > options_.max_size_factor * R * std::sqrt(c_hi)) return false;
    const bool regular = r >= det.min_radius_px && d.axis_ratio >= det.min_axis_ratio;
    if (regular) return r >= options_.min_size_factor * R;
    // A blob below the ordinary gates: only for a marker predicted to be foreshortened.
    const double pixel = 1.0 / 12.0;
    const double ar_lo = std::sqrt((0.25 * R * R * c_lo * c_lo + pixel) / (0.25 * R * R + pixel));
    return r >= 0.6 * R * std::sqrt(c_lo) && d.axis_ratio >= 0.7 * ar_lo &&
           d.axis_ratio <= std::sqrt((0.25 * R * R * c_hi * c_hi + pixel) / (0.25 * R * R + pixel)) + 0.2;
  }

  // Displacement (pixels) of marker m from its layout projection, interpolated from the labelled
  // neighbours (leave-one-out weighted median); the last seen offset when none are near.
  Eigen::Vector2d Field(int m, const std::vector<int>& label, double sigma_mm) const {
    std::vector<std::pair<double, double>> xs, ys;
    double total = 0;
    const double cutoff2 = 9.0 * sigma_mm * sigma_mm;
    for (const Neighbour& nb : neighbours_[m]) {
      const int n = nb.index;
      const double d2 = nb.surface_d2;
      if (label[n] < 0 || d2 > cutoff2) continue;
      const double w = std::exp(-0.5 * d2 / (sigma_mm * sigma_mm));
      const Eigen::Vector2d e = dots_[label[n]].center_px - proj_[n];
      xs.push_back({e.x(), w});
      ys.push_back({e.y(), w});
      total += w;
    }
    if (total < 0.05) return has_offset_[m] ? last_offset_[m] : Eigen::Vector2d::Zero();
    return Eigen::Vector2d(WeightedMedian(&xs), WeightedMedian(&ys));
  }

  const DotTrackerOptions& options_;
  const Camera& camera_;
  const MarkerPrior& prior_;
  std::vector<Eigen::Vector2d> proj_;
  std::vector<double> px_per_mm_;
  std::vector<bool> visible_;
  std::vector<double> facing_;
  struct Neighbour {
    int index;
    double d2;          // squared straight-line distance, mm^2
    double surface_d2;  // squared distance over the skin (infinity: beyond the prior's reach)
  };
  std::vector<std::vector<Neighbour>> neighbours_;
  std::vector<Eigen::Vector2d> last_offset_, position_, next_prediction_;
  std::vector<bool> has_offset_, tracked_;
  std::vector<Dot> dots_;
  std::vector<int> whole_;  // per detection: the index of the whole blob of a piece, else -1
  std::vector<std::vector<int>> pieces_;  // per whole blob: its pieces
  int ordinary_ = 0;  // dots_[0, ordinary_) passed the ordinary detection gates
  cv::Mat prev_lk_;
};

}  // namespace

Tracks2d TrackDots(const DotTrackerOptions& options,
                   const Camera& camera,
                   const MarkerPrior& prior,
                   const Rigid3d& head_from_rig,
                   int first_frame,
                   int num_frames,
                   double fps,
                   const PlateLoader& load_plate,
                   DotTrackerSummary* summary,
                   std::vector<std::vector<Dot>>* detections) {
  options.Check();
  camera.Check();
  const int M = int(prior.names.size());
  if (M == 0) SINEW_THROW_INPUT() << "TrackDots: the marker layout is empty";
  if (prior.position_in_head.rows() != M) {
    SINEW_THROW_INPUT() << "TrackDots: " << M << " marker names but " << prior.position_in_head.rows()
                        << " positions";
  }
  if (num_frames < 1) SINEW_THROW_INPUT() << "TrackDots: expected at least one frame, got " << num_frames;
  if (!Positive(fps)) SINEW_THROW_INPUT() << "TrackDots: fps: expected a positive rate, got " << fps;
  DotTrackerSummary local;
  DotTrackerSummary* s = summary ? summary : &local;
  *s = DotTrackerSummary();
  s->camera = camera.name;
  Tracks2d tracks;
  tracks.camera = camera.name;
  tracks.fps = fps;
  tracks.first_frame = first_frame;
  tracks.Resize(num_frames, prior.names);
  CameraTracker tracker(options, camera, prior, head_from_rig);
  Progress progress("track " + camera.name, num_frames, "frames");
  for (int f = 0; f < num_frames; ++f) {
    const cv::Mat image = load_plate(first_frame + f);
    if (image.cols != camera.width || image.rows != camera.height) {
      SINEW_THROW_INPUT() << "TrackDots: camera " << camera.name << " frame " << first_frame + f
                          << ": plate is " << image.cols << "x" << image.rows << ", calibration says "
                          << camera.width << "x" << camera.height;
    }
    const std::vector<int> label = tracker.Frame(PlateGray(image), f == 0, s);
    if (detections) {
      if (f == 0) detections->assign(num_frames, {});
      (*detections)[f] = tracker.dots();
    }
    for (int m = 0; m < M; ++m) {
      if (label[m] < 0) continue;
      const Eigen::Vector2d& p = tracker.dots()[label[m]].center_px;
      tracks.x_px(f, m) = p.x();
      tracks.y_px(f, m) = p.y();
      tracks.weight(f, m) = 1.0;
      ++s->samples;
    }
    ++s->frames;
    progress.Advance();
  }
  progress.Finish();
  SINEW_LOG(Debug) << "track " << camera.name << ": " << s->samples << " samples, " << s->tracked
                   << " tracked, " << s->dropped << " dropped, " << s->reacquired << " re-acquired";
  return tracks;
}

}  // namespace sinew
