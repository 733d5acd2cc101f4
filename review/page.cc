#include "review/page.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <queue>
#include <set>

#include "core/error.h"
#include "core/json.h"
#include "review/page_script.h"

namespace sinew {
namespace {

int16_t Quantise(double v) {
  if (!std::isfinite(v)) return kPageMissing;
  const double q = std::round(v * kPageUnitsPerPixel);
  if (q <= -32767 || q >= 32767) return kPageMissing;
  return int16_t(q);
}

void PushPoint(const Eigen::Vector2d& p, bool keep, std::vector<int16_t>* out) {
  const bool ok = keep && std::isfinite(p.x()) && std::isfinite(p.y());
  const int16_t x = ok ? Quantise(p.x()) : kPageMissing, y = ok ? Quantise(p.y()) : kPageMissing;
  out->push_back(x == kPageMissing || y == kPageMissing ? kPageMissing : x);
  out->push_back(x == kPageMissing || y == kPageMissing ? kPageMissing : y);
}

// Visible runs of a polyline as [layer, n, points...] entries.
void PushPolyline(int layer, const Polyline2d& line, std::vector<int16_t>* out) {
  const int n = int(line.px.size());
  auto flush = [&](int begin, int end, bool close) {
    const int count = end - begin + (close ? 1 : 0);
    if (count < 2) return;
    out->push_back(int16_t(layer));
    out->push_back(int16_t(count));
    for (int k = begin; k < end; ++k) PushPoint(line.px[k], true, out);
    if (close) PushPoint(line.px[begin], true, out);
  };
  const bool all = std::all_of(line.visible.begin(), line.visible.end(), [](uint8_t v) { return v != 0; });
  if (all && line.closed && n >= 3) return flush(0, n, true);
  int begin = -1;
  for (int k = 0; k <= n; ++k) {
    const bool ok = k < n && line.visible[k] && Quantise(line.px[k].x()) != kPageMissing &&
                    Quantise(line.px[k].y()) != kPageMissing;
    if (ok && begin < 0) begin = k;
    if (!ok && begin >= 0) {
      flush(begin, k, false);
      begin = -1;
    }
  }
}

std::string Base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += kAlphabet[(v >> s) & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = uint8_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= uint8_t(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string Deflate(const std::string& raw) {
  uLongf size = compressBound(uLong(raw.size()));
  std::string out(size, '\0');
  const int rc = compress2(reinterpret_cast<Bytef*>(&out[0]), &size, reinterpret_cast<const Bytef*>(raw.data()),
                           uLong(raw.size()), 6);
  SINEW_CHECK(rc == Z_OK) << "zlib compress2 failed: " << rc;
  out.resize(size);
  return out;
}

void AppendU32(uint32_t v, std::string* out) {
  for (int k = 0; k < 4; ++k) out->push_back(char((v >> (8 * k)) & 255));
}

// One chunk of consecutive records of a camera: header, offsets, delta-coded fixed parts.
std::string EncodeChunk(const std::vector<std::vector<int16_t>>& records, size_t begin, size_t end, size_t fixed) {
  std::string raw;
  AppendU32(uint32_t(end - begin), &raw);
  uint32_t offset = 0;
  for (size_t r = begin; r < end; ++r) {
    AppendU32(offset, &raw);
    offset += uint32_t(records[r].size());
  }
  AppendU32(offset, &raw);
  const std::vector<int16_t>* previous = nullptr;
  for (size_t r = begin; r < end; ++r) {
    const std::vector<int16_t>& rec = records[r];
    SINEW_CHECK_GE(rec.size(), fixed);
    for (size_t k = 0; k < rec.size(); ++k) {
      uint16_t v = uint16_t(rec[k]);
      if (previous && k < fixed) v = uint16_t(v - uint16_t((*previous)[k]));
      raw.push_back(char(v & 255));
      raw.push_back(char(v >> 8));
    }
    previous = &rec;
  }
  return Base64(Deflate(raw));
}

// JSON for a <script> element: "</" would end it.
std::string ScriptSafe(const std::string& json) {
  std::string out;
  out.reserve(json.size());
  for (size_t i = 0; i < json.size(); ++i) {
    if (json[i] == '<' && i + 1 < json.size() && json[i + 1] == '/') {
      out += "<\\/";
      ++i;
    } else {
      out += json[i];
    }
  }
  return out;
}

std::string Escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '&') o += "&amp;";
    else if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

Json Rounded(const std::vector<double>& values, double scale) {
  Json a = Json::array();
  for (double v : values) a.push_back(std::isfinite(v) ? Json(std::round(v * scale) / scale) : Json(nullptr));
  return a;
}

}  // namespace

PageWire MakePageWire(const Eigen::MatrixX3d& neutral,
                      const FaceMatrix& faces,
                      const std::vector<int>& face_mask,
                      int count) {
  PageWire wire;
  const int N = int(neutral.rows());
  if (N == 0 || count <= 0) return wire;
  std::vector<int> candidates = face_mask;
  if (candidates.empty()) {
    candidates.resize(N);
    for (int v = 0; v < N; ++v) candidates[v] = v;
  }
  count = std::min<int>(count, int(candidates.size()));
  // Farthest-point samples, starting from the candidate nearest the centroid (deterministic).
  Eigen::RowVector3d centroid = Eigen::RowVector3d::Zero();
  for (int v : candidates) centroid += neutral.row(v);
  centroid /= double(candidates.size());
  std::vector<double> d2(candidates.size(), std::numeric_limits<double>::infinity());
  int next = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < candidates.size(); ++i) {
    const double d = (neutral.row(candidates[i]) - centroid).squaredNorm();
    if (d < best) best = d, next = int(i);
  }
  for (int s = 0; s < count; ++s) {
    const int v = candidates[next];
    wire.vertex_ids.push_back(v);
    double far = -1;
    int far_i = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      d2[i] = std::min(d2[i], (neutral.row(candidates[i]) - neutral.row(v)).squaredNorm());
      if (d2[i] > far) far = d2[i], far_i = int(i);
    }
    next = far_i;
  }
  // Geodesic Voronoi regions (multi-source Dijkstra over mesh edges) and their adjacency.
  std::vector<std::vector<std::pair<int, double>>> adjacent(N);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = faces(f, k), b = faces(f, (k + 1) % 3);
      const double len = (neutral.row(a) - neutral.row(b)).norm();
      adjacent[a].push_back({b, len});
      adjacent[b].push_back({a, len});
    }
  }
  std::vector<double> dist(N, std::numeric_limits<double>::infinity());
  std::vector<int> region(N, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (size_t s = 0; s < wire.vertex_ids.size(); ++s) {
    dist[wire.vertex_ids[s]] = 0;
    region[wire.vertex_ids[s]] = int(s);
    queue.push({0.0, wire.vertex_ids[s]});
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (const auto& [w, len] : adjacent[v]) {
      if (d + len < dist[w]) {
        dist[w] = d + len;
        region[w] = region[v];
        queue.push({dist[w], w});
      }
    }
  }
  std::set<std::pair<int, int>> edges;
  for (int v = 0; v < N; ++v) {
    for (const auto& [w, len] : adjacent[v]) {
      const int a = region[v], b = region[w];
      if (a >= 0 && b >= 0 && a != b) edges.insert({std::min(a, b), std::max(a, b)});
    }
  }
  wire.edges.assign(edges.begin(), edges.end());
  return wire;
}

std::vector<int16_t> EncodePageRecord(const ProjectedFrame& p, const CameraObservations& obs) {
  std::vector<int16_t> out;
  for (size_t k = 0; k < p.skin_points.size(); ++k) PushPoint(p.skin_points[k], p.skin_point_visible[k] != 0, &out);
  const int M = int(p.markers.cols());
  for (int m = 0; m < M; ++m) PushPoint(p.markers.col(m), true, &out);
  for (int m = 0; m < M; ++m)
    PushPoint(m < obs.markers.cols() ? Eigen::Vector2d(obs.markers.col(m)) : Eigen::Vector2d::Constant(NAN), true,
              &out);
  for (int s = 0; s < 2; ++s) PushPoint(p.pupil_centre[s], true, &out);
  for (int s = 0; s < 2; ++s) PushPoint(obs.pupils[s], true, &out);
  for (int s = 0; s < 2; ++s) PushPoint(p.incisor[s], true, &out);
  for (int s = 0; s < 2; ++s) PushPoint(obs.incisors[s], true, &out);
  for (int s = 0; s < 2; ++s)
    for (const Polyline2d& line : p.teeth_silhouette[s]) PushPolyline(1 + s, line, &out);
  for (int s = 0; s < 2; ++s) PushPolyline(3 + s, p.iris[s], &out);
  for (int s = 0; s < 2; ++s) PushPolyline(5 + s, p.pupil[s], &out);
  return out;
}

std::string ReviewPageHtml(const PageData& data) {
  const int F = int(data.frames.size()), C = int(data.cameras.size());
  SINEW_CHECK(!data.solves.empty());
  SINEW_CHECK_GT(data.chunk_frames, 0);
  const size_t fixed = 2 * data.wire.vertex_ids.size() + 4 * size_t(data.markers) + 16;
  Json meta = Json::object();
  meta["shot"] = data.shot;
  meta["fps"] = data.fps;
  meta["frames"] = data.frames;
  meta["cameras"] = data.cameras;
  meta["sizes"] = Json::array();
  for (const auto& s : data.camera_sizes) meta["sizes"].push_back({s.first, s.second});
  meta["wire_count"] = data.wire.vertex_ids.size();
  meta["wire_edges"] = Json::array();
  for (const auto& e : data.wire.edges) {
    meta["wire_edges"].push_back(e.first);
    meta["wire_edges"].push_back(e.second);
  }
  meta["markers"] = data.markers;
  meta["marker_names"] = data.marker_names;
  meta["units_per_px"] = kPageUnitsPerPixel;
  meta["missing"] = kPageMissing;
  meta["plates"] = data.plate_pattern;
  meta["chunk_frames"] = data.chunk_frames;
  meta["thresholds"] = {{"marker_rms_px", data.thresholds.marker_rms_px},
                        {"pupil_px", data.thresholds.pupil_px},
                        {"teeth_px", data.thresholds.teeth_px}};
  meta["flagged"] = Json::array();
  for (const FlaggedFrame& f : data.flagged) {
    std::string why;
    for (const std::string& r : f.reasons) why += (why.empty() ? "" : "; ") + r;
    meta["flagged"].push_back({{"frame", f.frame}, {"camera", f.camera}, {"why", why}});
  }
  meta["solves"] = Json::array();
  std::string chunks;
  for (size_t s = 0; s < data.solves.size(); ++s) {
    const PageSolve& solve = data.solves[s];
    SINEW_CHECK_EQ(int(solve.records.size()), C);
    Json js = {{"label", solve.label}};
    js["jaw"] = Json::array();
    for (const ReportCurve& c : solve.jaw) js["jaw"].push_back({{"name", c.name}, {"values", Rounded(c.values, 1e5)}});
    js["eye"] = Json::array();
    for (const ReportCurve& c : solve.eye) js["eye"].push_back({{"name", c.name}, {"values", Rounded(c.values, 1e3)}});
    js["marker_rms_px"] = Json::array();
    for (int c = 0; c < C; ++c) {
      std::vector<double> rms(F);
      for (int i = 0; i < F; ++i) {
        const double v = solve.errors[c][i].marker_rms_px;
        rms[i] = v >= 0 ? v : NAN;
      }
      js["marker_rms_px"].push_back(Rounded(rms, 1e3));
    }
    meta["solves"].push_back(js);
    for (int c = 0; c < C; ++c) {
      SINEW_CHECK_EQ(int(solve.records[c].size()), F);
      for (int b = 0; b * data.chunk_frames < F; ++b) {
        const size_t begin = size_t(b) * data.chunk_frames, end = std::min<size_t>(F, begin + data.chunk_frames);
        chunks += "<script type=\"application/octet-stream\" id=\"d" + std::to_string(s) + "_" + std::to_string(c) +
                  "_" + std::to_string(b) + "\">" + EncodeChunk(solve.records[c], begin, end, fixed) + "</script>\n";
      }
    }
  }
  std::string html;
  html += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>sinew review: " +
          Escape(data.shot) + "</title>\n<style>" + std::string(kReviewPageCss) + "</style></head>\n<body>\n";
  html += kReviewPageBody;
  html += "<script type=\"application/json\" id=\"meta\">" + ScriptSafe(meta.dump()) + "</script>\n";
  html += chunks;
  html += "<script>" + std::string(kReviewPageScript) + "</script>\n</body></html>\n";
  return html;
}

}  // namespace sinew
