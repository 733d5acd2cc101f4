#include "review/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <sstream>

#include "core/error.h"

namespace sinew {
namespace {

std::string Fmt(double v, int digits = 2) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

std::string Escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#17becf", "#8c564b", "#e377c2"};

constexpr double kPlotW = 960, kPlotH = 200, kLeft = 52, kRight = 12, kTop = 22, kBottom = 24;

// Line plot of curves over frame numbers; `highlight` curves get colours and a legend, the
// rest are drawn thin grey.
std::string SvgPlot(const std::string& title, const std::vector<int>& frames, const std::vector<ReportCurve>& curves,
                    const std::vector<int>& highlight, const std::string& unit) {
  std::ostringstream o;
  double lo = 1e300, hi = -1e300;
  for (const ReportCurve& c : curves)
    for (double v : c.values)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!(lo <= hi)) lo = -1, hi = 1;
  if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
  const double pad = 0.05 * (hi - lo);
  lo -= pad;
  hi += pad;
  const int n = int(frames.size());
  const double f0 = n ? frames.front() : 0, f1 = n > 1 ? frames.back() : f0 + 1;
  auto X = [&](double f) { return kLeft + (f - f0) / (f1 - f0) * (kPlotW - kLeft - kRight); };
  auto Y = [&](double v) { return kTop + (hi - v) / (hi - lo) * (kPlotH - kTop - kBottom); };
  o << "<svg class=\"plot\" width=\"" << kPlotW << "\" height=\"" << kPlotH << "\" viewBox=\"0 0 " << kPlotW << " "
    << kPlotH << "\">\n";
  o << "<text x=\"" << kLeft << "\" y=\"14\" class=\"t\">" << Escape(title) << (unit.empty() ? "" : " (" + unit + ")")
    << "</text>\n";
  o << "<rect x=\"" << kLeft << "\" y=\"" << kTop << "\" width=\"" << kPlotW - kLeft - kRight << "\" height=\""
    << kPlotH - kTop - kBottom << "\" fill=\"none\" stroke=\"#bbb\"/>\n";
  for (int k = 0; k <= 4; ++k) {
    const double v = lo + (hi - lo) * k / 4;
    o << "<text x=\"" << kLeft - 4 << "\" y=\"" << Y(v) + 4 << "\" class=\"a\" text-anchor=\"end\">" << Fmt(v, 2)
      << "</text>\n";
  }
  for (int k = 0; k <= 8 && n; ++k) {
    const double f = f0 + (f1 - f0) * k / 8;
    o << "<text x=\"" << X(f) << "\" y=\"" << kPlotH - 8 << "\" class=\"a\" text-anchor=\"middle\">" << int(std::lround(f))
      << "</text>\n";
  }
  if (lo < 0 && hi > 0)
    o << "<line x1=\"" << kLeft << "\" x2=\"" << kPlotW - kRight << "\" y1=\"" << Y(0) << "\" y2=\"" << Y(0)
      << "\" stroke=\"#ddd\"/>\n";
  auto path = [&](const ReportCurve& c, const std::string& colour, double width) {
    o << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"" << width << "\" points=\"";
    for (int i = 0; i < n && i < int(c.values.size()); ++i) {
      if (!std::isfinite(c.values[i])) continue;
      o << Fmt(X(frames[i]), 1) << "," << Fmt(Y(c.values[i]), 1) << " ";
    }
    o << "\"><title>" << Escape(c.name) << "</title></polyline>\n";
  };
  std::vector<bool> is_high(curves.size(), false);
  for (int h : highlight) is_high[h] = true;
  for (size_t c = 0; c < curves.size(); ++c)
    if (!is_high[c]) path(curves[c], "#ccc", 0.7);
  double lx = kLeft + 8;
  for (size_t k = 0; k < highlight.size(); ++k) {
    const std::string colour = kPalette[k % 8];
    path(curves[highlight[k]], colour, 1.4);
    o << "<text x=\"" << lx << "\" y=\"" << kTop + 12 << "\" class=\"a\" fill=\"" << colour << "\">"
      << Escape(curves[highlight[k]].name) << "</text>\n";
    lx += 9 + 6.2 * curves[highlight[k]].name.size();
  }
  o << "</svg>\n";
  return o.str();
}

std::string ErrorColour(double e, double threshold) {
  if (e < 0) return "#eee";
  const double r = std::min(1.0, e / threshold);
  if (e > threshold) return "#d62728";
  // Green -> yellow as the error approaches the threshold.
  const int red = int(std::lround(60 + 180 * r)), green = int(std::lround(170 + 40 * r));
  char buf[16];
  std::snprintf(buf, sizeof(buf), "#%02x%02x3c", red, green);
  return buf;
}

}  // namespace

void ReviewThresholds::Check() const {
  if (!(marker_rms_px > 0)) SINEW_THROW_INPUT() << "thresholds.marker_rms_px: expected > 0, got " << marker_rms_px;
  if (!(pupil_px > 0)) SINEW_THROW_INPUT() << "thresholds.pupil_px: expected > 0, got " << pupil_px;
  if (!(teeth_px > 0)) SINEW_THROW_INPUT() << "thresholds.teeth_px: expected > 0, got " << teeth_px;
}

bool FlagFrame(int frame,
               const std::vector<std::string>& cameras,
               const std::vector<FrameErrors>& errors,
               const ReviewThresholds& t,
               FlaggedFrame* flag) {
  FlaggedFrame f;
  f.frame = frame;
  double worst = 0;
  auto check = [&](const std::string& cam, const std::string& what, double e, double threshold) {
    if (e < 0 || e <= threshold) return;
    f.reasons.push_back(cam + ": " + what + " " + Fmt(e, 1) + " px > " + Fmt(threshold, 1));
    if (e / threshold > worst) {
      worst = e / threshold;
      f.camera = cam;
    }
  };
  for (size_t c = 0; c < cameras.size() && c < errors.size(); ++c) {
    const FrameErrors& e = errors[c];
    check(cameras[c], "marker rms", e.marker_rms_px, t.marker_rms_px);
    check(cameras[c], "pupil L", e.pupil_px[0], t.pupil_px);
    check(cameras[c], "pupil R", e.pupil_px[1], t.pupil_px);
    check(cameras[c], "upper teeth", e.teeth_px[0], t.teeth_px);
    check(cameras[c], "lower teeth", e.teeth_px[1], t.teeth_px);
  }
  if (f.reasons.empty()) return false;
  *flag = f;
  return true;
}

std::string ReportHtml(const ReportData& d) {
  std::ostringstream o;
  const int n = int(d.frames.size());
  o << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>sinew review: " << Escape(d.shot)
    << "</title>\n<style>\n"
       "body{font:14px/1.4 sans-serif;margin:24px;color:#222;max-width:1000px}\n"
       "h1{font-size:20px}h2{font-size:16px;margin-top:28px;border-bottom:1px solid #ddd}\n"
       "svg .t{font:bold 12px sans-serif}svg .a{font:10px sans-serif;fill:#555}\n"
       "table{border-collapse:collapse}td,th{padding:3px 8px;border-bottom:1px solid #eee;text-align:left;vertical-align:top}\n"
       ".note{color:#a60}.ok{color:#2a2}.bad{color:#c22}\n"
       "</style></head><body>\n";
  o << "<h1>Review of shot " << Escape(d.shot) << "</h1>\n";
  o << "<p>" << n << " frames";
  if (n) o << " (" << d.frames.front() << "&ndash;" << d.frames.back() << ", " << Fmt(d.fps, 3) << " fps)";
  o << ", cameras: " << Escape([&] {
    std::string s;
    for (const auto& c : d.cameras) s += (s.empty() ? "" : ", ") + c;
    return s;
  }()) << ".<br>Thresholds: marker RMS " << Fmt(d.thresholds.marker_rms_px, 1) << " px, pupils "
    << Fmt(d.thresholds.pupil_px, 1) << " px, teeth " << Fmt(d.thresholds.teeth_px, 1) << " px.</p>\n";
  for (const std::string& note : d.notes) o << "<p class=\"note\">" << Escape(note) << "</p>\n";
  o << "<p class=\"" << (d.flagged.empty() ? "ok" : "bad") << "\"><b>" << d.flagged.size()
    << " flagged frame" << (d.flagged.size() == 1 ? "" : "s") << "</b>";
  if (!d.flagged.empty()) o << " &mdash; <a href=\"#flagged\">list</a>";
  if (!d.contact_sheet.empty()) o << " &middot; <a href=\"" << Escape(d.contact_sheet) << "\">contact sheet</a>";
  o << "</p>\n";

  // Error strips per camera.
  o << "<h2>Per-frame errors</h2>\n";
  const double strip_w = kPlotW - kLeft - kRight;
  const double cell = n ? strip_w / n : 1;
  std::map<int, bool> flagged;
  for (const FlaggedFrame& f : d.flagged) flagged[f.frame] = true;
  for (size_t c = 0; c < d.cameras.size(); ++c) {
    const std::string& cam = d.cameras[c];
    struct Row {
      std::string name;
      double threshold;
      std::function<double(const FrameErrors&)> get;
    };
    std::vector<Row> rows = {{"marker rms", d.thresholds.marker_rms_px, [](const FrameErrors& e) { return e.marker_rms_px; }},
                             {"pupils", d.thresholds.pupil_px,
                              [](const FrameErrors& e) { return std::max(e.pupil_px[0], e.pupil_px[1]); }},
                             {"teeth", d.thresholds.teeth_px,
                              [](const FrameErrors& e) { return std::max(e.teeth_px[0], e.teeth_px[1]); }}};
    std::vector<Row> used;
    for (const Row& r : rows) {
      bool any = false;
      for (int i = 0; i < n && !any; ++i) any = r.get(d.errors[c][i]) >= 0;
      if (any) used.push_back(r);
    }
    const double row_h = 16;
    const double h = 20 + row_h * std::max<size_t>(1, used.size()) + 4;
    o << "<svg class=\"strip\" width=\"" << kPlotW << "\" height=\"" << h << "\">\n";
    o << "<text x=\"" << kLeft << "\" y=\"13\" class=\"t\">" << Escape(cam) << "</text>\n";
    for (size_t r = 0; r < used.size(); ++r) {
      const double y = 18 + r * row_h;
      o << "<text x=\"" << kLeft - 4 << "\" y=\"" << y + 11 << "\" class=\"a\" text-anchor=\"end\">" << used[r].name
        << "</text>\n";
      for (int i = 0; i < n; ++i) {
        const double e = used[r].get(d.errors[c][i]);
        const std::string fill = ErrorColour(e, used[r].threshold);
        const bool link = flagged.count(d.frames[i]) && d.overlays.count(cam) && d.overlays.at(cam).count(d.frames[i]);
        if (link) o << "<a href=\"" << Escape(d.overlays.at(cam).at(d.frames[i])) << "\">";
        o << "<rect x=\"" << Fmt(kLeft + i * cell, 2) << "\" y=\"" << y << "\" width=\"" << Fmt(std::max(cell, 0.6), 2)
          << "\" height=\"" << row_h - 2 << "\" fill=\"" << fill << "\"><title>frame " << d.frames[i] << ": "
          << (e < 0 ? std::string("no observation") : Fmt(e, 2) + " px") << "</title></rect>";
        if (link) o << "</a>";
      }
      o << "\n";
    }
    if (used.empty()) o << "<text x=\"" << kLeft << "\" y=\"30\" class=\"a\">no observations</text>\n";
    o << "</svg><br>\n";
  }

  // Curves.
  o << "<h2>Curves</h2>\n";
  auto top = [](const std::vector<ReportCurve>& curves, size_t k) {
    std::vector<std::pair<double, int>> mag;
    for (size_t c = 0; c < curves.size(); ++c) {
      double m = 0;
      for (double v : curves[c].values)
        if (std::isfinite(v)) m = std::max(m, std::abs(v));
      mag.emplace_back(-m, int(c));
    }
    std::sort(mag.begin(), mag.end());
    std::vector<int> out;
    for (size_t i = 0; i < std::min(k, mag.size()); ++i) out.push_back(mag[i].second);
    return out;
  };
  if (!d.jaw.empty()) {
    std::vector<int> all;
    for (size_t i = 0; i < d.jaw.size(); ++i) all.push_back(int(i));
    o << SvgPlot("Jaw controls", d.frames, d.jaw, all, "") << "<br>\n";
  }
  if (!d.eye.empty()) {
    std::vector<int> all;
    for (size_t i = 0; i < d.eye.size(); ++i) all.push_back(int(i));
    o << SvgPlot("Eye angles", d.frames, d.eye, all, "degrees") << "<br>\n";
  }
  if (!d.strain.empty()) {
    o << SvgPlot("Strains (" + std::to_string(d.strain.size()) + " curves; the 6 largest coloured)", d.frames, d.strain,
                 top(d.strain, 6), "")
      << "<br>\n";
  }
  if (d.jaw.empty() && d.eye.empty() && d.strain.empty()) o << "<p>No curves.</p>\n";

  // Flagged frames.
  o << "<h2 id=\"flagged\">Flagged frames</h2>\n";
  if (d.flagged.empty()) {
    o << "<p class=\"ok\">None over the thresholds.</p>\n";
  } else {
    o << "<table><tr><th>frame</th><th>overlays</th><th>why</th></tr>\n";
    for (const FlaggedFrame& f : d.flagged) {
      o << "<tr><td>" << f.frame << "</td><td>";
      for (const std::string& cam : d.cameras) {
        if (d.overlays.count(cam) && d.overlays.at(cam).count(f.frame))
          o << "<a href=\"" << Escape(d.overlays.at(cam).at(f.frame)) << "\">" << Escape(cam) << "</a> ";
      }
      o << "</td><td>";
      for (size_t r = 0; r < f.reasons.size(); ++r) o << (r ? "<br>" : "") << Escape(f.reasons[r]);
      o << "</td></tr>\n";
    }
    o << "</table>\n";
  }
  o << "<p style=\"color:#888\">Generated by sinew review " << SINEW_VERSION << ".</p>\n</body></html>\n";
  return o.str();
}

}  // namespace sinew
