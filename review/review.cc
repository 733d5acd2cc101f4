#include "review/review.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/logging.h"
#include "core/media.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "review/draw.h"
#include "review/image_io.h"
#include "review/page.h"

namespace sinew {
namespace {

std::string FrameName(int frame, const std::string& ext) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.", frame);
  return buf + ext;
}

Eigen::Vector2d Sample(const Tracks2d* t, int frame, int m) {
  if (t == nullptr || m < 0) return Eigen::Vector2d::Constant(NAN);
  const int row = frame - t->first_frame;
  if (row < 0 || row >= t->num_frames() || !t->Valid(row, m)) return Eigen::Vector2d::Constant(NAN);
  return Eigen::Vector2d(t->x_px(row, m), t->y_px(row, m));
}

const Tracks2d* FindTracks(const std::map<std::string, Tracks2d>& m, const std::string& camera) {
  auto it = m.find(camera);
  return it == m.end() ? nullptr : &it->second;
}

// Linear RGB -> 8-bit sRGB BGR for the encoders and the video writer: a table over 2^16 steps
// of [0, 1] (within 0.05 of a code of the exact curve; 0 and 1 exact).
cv::Mat ToBgr8(const cv::Mat& rgb_linear) {
  constexpr int kSteps = 65536;
  static const std::vector<uint8_t> lut = [] {
    std::vector<uint8_t> t(kSteps + 1);
    for (int i = 0; i <= kSteps; ++i) t[i] = uint8_t(std::lround(255.0 * LinearToSrgb(double(i) / kSteps)));
    return t;
  }();
  cv::Mat out(rgb_linear.rows, rgb_linear.cols, CV_8UC3);
  for (int y = 0; y < out.rows; ++y) {
    const cv::Vec3f* src = rgb_linear.ptr<cv::Vec3f>(y);
    cv::Vec3b* dst = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      for (int k = 0; k < 3; ++k) {
        const float v = src[x][2 - k];  // NaN -> 0
        const int i = v > 0 ? (v < 1 ? int(v * float(kSteps) + 0.5f) : kSteps) : 0;
        dst[x][k] = lut[i];
      }
    }
  }
  return out;
}

// Overlay images: 8-bit formats go through ToBgr8 and OpenCV's encoders with fast settings
// (JPEG quality 90, PNG compression level 1), written atomically; EXR through WritePlate.
void WriteOverlay(const std::string& path, const std::string& ext, const cv::Mat& rgb_linear) {
  if (ext == "exr") {
    WritePlate(path, rgb_linear);
    return;
  }
  std::vector<int> params;
  if (ext == "jpg") params = {cv::IMWRITE_JPEG_QUALITY, 90};
  if (ext == "png") params = {cv::IMWRITE_PNG_COMPRESSION, 1};
  std::vector<uint8_t> bytes;
  if (!media::EncodeImage("." + ext, ToBgr8(rgb_linear), &bytes, params)) SINEW_THROW_INPUT() << path << ": cannot encode image";
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace

void ReviewOptions::Check() const {
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (every < 1) SINEW_THROW_INPUT() << "--every: expected >= 1, got " << every;
  if (image_format != "jpg" && image_format != "png" && image_format != "exr")
    SINEW_THROW_INPUT() << "--format: expected jpg, png or exr, got '" << image_format << "'";
  if (first_frame != kUnset && last_frame != kUnset && last_frame < first_frame)
    SINEW_THROW_INPUT() << "--frames: last frame " << last_frame << " is before the first " << first_frame;
  if (contact_columns < 1) SINEW_THROW_INPUT() << "--contact-columns: expected >= 1, got " << contact_columns;
  if (contact_width_px < 16) SINEW_THROW_INPUT() << "contact_width_px: expected >= 16, got " << contact_width_px;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
  if (!(page_plate_scale > 0 && page_plate_scale <= 1))
    SINEW_THROW_INPUT() << "--page-scale: expected a plate scale in (0, 1], got " << page_plate_scale;
  if (page_plate_quality < 1 || page_plate_quality > 100)
    SINEW_THROW_INPUT() << "page_plate_quality: expected 1..100, got " << page_plate_quality;
  if (page_wire_vertices < 0) SINEW_THROW_INPUT() << "page_wire_vertices: expected >= 0, got " << page_wire_vertices;
  thresholds.Check();
}

CameraObservations ObservationsAt(const ReviewInputs& inputs, const std::string& camera, int frame) {
  CameraObservations o;
  const int M = int(inputs.scene.marker_names.size());
  o.markers.setConstant(2, M, NAN);
  if (const Tracks2d* t = FindTracks(inputs.markers2d, camera)) {
    // Column lookups are cached per tracks object (names rarely change between calls).
    for (int m = 0; m < M; ++m) o.markers.col(m) = Sample(t, frame, t->MarkerIndex(inputs.scene.marker_names[m]));
  }
  const Tracks2d* p = FindTracks(inputs.pupils2d, camera);
  const Tracks2d* t = FindTracks(inputs.teeth2d, camera);
  const char* eyes[2] = {"eye_left", "eye_right"};
  const char* teeth[2] = {"teeth_upper", "teeth_lower"};
  for (int s = 0; s < 2; ++s) {
    if (p) o.pupils[s] = Sample(p, frame, p->MarkerIndex(eyes[s]));
    if (t) o.incisors[s] = Sample(t, frame, t->MarkerIndex(teeth[s]));
  }
  return o;
}

cv::Mat LoadPlateRgb(const std::string& path, const Camera& camera) {
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": plate of camera " << camera.name << " is missing";
  cv::Mat plate = ReadPlate(path);
  if (plate.cols != camera.width || plate.rows != camera.height) {
    SINEW_THROW_INPUT() << path << ": plate is " << plate.cols << " x " << plate.rows << " but camera " << camera.name
                        << " is " << camera.width << " x " << camera.height << " (calibration)";
  }
  if (plate.channels() == 1) {
    cv::Mat rgb;
    cv::cvtColor(plate, rgb, cv::COLOR_GRAY2RGB);
    return rgb;
  }
  return plate;
}

ReviewSummary RunReview(const ReviewOptions& options, const ReviewInputs& inputs) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  SINEW_CHECK(bool(inputs.frame_source)) << "ReviewInputs::frame_source is empty";
  if (inputs.frame_count <= 0) SINEW_THROW_INPUT() << "review: the inputs hold no frames";

  // Cameras.
  std::vector<const Camera*> cameras;
  if (options.cameras.empty()) {
    for (const Camera& c : inputs.calibration.cameras) cameras.push_back(&c);
  } else {
    for (const std::string& name : options.cameras) {
      if (inputs.calibration.Find(name) < 0) {
        std::string known;
        for (const std::string& n : inputs.calibration.Names()) known += (known.empty() ? "" : ", ") + n;
        SINEW_THROW_INPUT() << "--cameras: unknown camera '" << name << "' (the calibration has: " << known << ")";
      }
      cameras.push_back(&inputs.calibration.Get(name));
    }
  }
  if (cameras.empty()) SINEW_THROW_INPUT() << "review: the calibration has no cameras";
  for (const auto* tracks : {&inputs.markers2d, &inputs.pupils2d, &inputs.teeth2d}) {
    for (const auto& t : *tracks) {
      if (inputs.calibration.Find(t.first) < 0)
        SINEW_THROW_INPUT() << "review: 2D tracks name camera '" << t.first << "', which the calibration lacks";
    }
  }
  std::vector<std::string> camera_names;
  for (const Camera* c : cameras) camera_names.push_back(c->name);

  // Frames.
  const int avail0 = inputs.first_frame, avail1 = inputs.first_frame + inputs.frame_count - 1;
  const int f0 = options.first_frame == ReviewOptions::kUnset ? avail0 : options.first_frame;
  const int f1 = options.last_frame == ReviewOptions::kUnset ? avail1 : options.last_frame;
  if (f0 < avail0 || f1 > avail1 || f0 > f1) {
    SINEW_THROW_INPUT() << "--frames: " << f0 << ":" << f1 << " is outside the frames available, " << avail0 << ":"
                        << avail1;
  }
  std::vector<int> frames;
  for (int f = f0; f <= f1; ++f) frames.push_back(f);
  const int F = int(frames.size()), C = int(cameras.size());

  // Plates: every reviewed frame of a camera with plates must exist (checked before any work).
  std::vector<bool> has_plates(C, false);
  for (int c = 0; c < C; ++c) {
    const std::string first = inputs.plate_path ? inputs.plate_path(cameras[c]->name, frames[0]) : "";
    has_plates[c] = !first.empty();
    if (!has_plates[c]) continue;
    int missing = 0;
    std::string first_missing;
    for (int f : frames) {
      const std::string p = inputs.plate_path(cameras[c]->name, f);
      if (!FileExists(p)) {
        if (missing++ == 0) first_missing = p;
      }
    }
    if (missing) {
      SINEW_THROW_INPUT() << first_missing << ": plates of camera " << cameras[c]->name << " are missing for "
                          << missing << " of the " << F << " reviewed frames (" << f0 << ":" << f1
                          << "); the plate count does not match the shot";
    }
    LoadPlateRgb(first, *cameras[c]);  // size check up front
  }
  bool any_plates = false, all_plates = true;
  for (int c = 0; c < C; ++c) any_plates |= has_plates[c], all_plates &= has_plates[c];
  if (any_plates && !all_plates) {
    std::string with, without;
    for (int c = 0; c < C; ++c) (has_plates[c] ? with : without) += (has_plates[c] ? with : without).empty() ? cameras[c]->name : ", " + cameras[c]->name;
    SINEW_THROW_INPUT() << "review: cameras " << with << " have plates but " << without
                        << " have none; review cameras with plates (--cameras) or add the missing plates";
  }
  if (!any_plates) {
    SINEW_LOG(Warning) << "review: the shot has no plates; overlays are drawn on a dark background";
  }

  StagedDirectory out(options.out_dir);
  const std::string ext = options.image_format;
  for (const Camera* c : cameras) MakeDirectories(JoinPath(out.path(), "overlays", c->name));

  // Video writers.
  std::vector<media::VideoWriter> writers(C);
  ReviewSummary summary;
  std::vector<std::string> notes;
  if (options.video) {
    MakeDirectories(JoinPath(out.path(), "video"));
    const double fps = inputs.fps / options.every;
    bool ok = true;
    for (int c = 0; c < C && ok; ++c) {
      const std::string path = JoinPath(out.path(), "video", cameras[c]->name + ".mp4");
      try {
        writers[c].Open(path, media::Fourcc('m', 'p', '4', 'v'), fps,
                        cv::Size(cameras[c]->width, cameras[c]->height), true);
      } catch (const cv::Exception&) {
      }
      ok = writers[c].IsOpened();
    }
    if (!ok) {
      summary.video_note = "MP4 video not written: OpenCV's video writer could not open an mp4v encoder on this "
                           "system (install an OpenCV build with FFmpeg/GStreamer video support)";
      SINEW_LOG(Warning) << "review: " << summary.video_note << "; continuing without video";
      notes.push_back(summary.video_note);
      for (media::VideoWriter& w : writers) w.Release();
    }
  }

  // Contact sheet: evenly spaced frames among the every-K sample.
  std::vector<int> sampled;
  for (int i = 0; i < F; i += options.every) sampled.push_back(frames[i]);
  std::set<int> contact_frames;
  if (options.contact_sheet) {
    const int k = std::min<int>(options.contact_columns, int(sampled.size()));
    for (int i = 0; i < k; ++i) contact_frames.insert(sampled[k > 1 ? size_t(std::lround(double(i) * (sampled.size() - 1) / (k - 1))) : 0]);
  }
  std::map<std::pair<int, int>, cv::Mat> thumbs;  // (frame, camera) -> linear RGB thumbnail
  std::mutex thumbs_mutex;

  std::vector<std::vector<FrameErrors>> errors(C, std::vector<FrameErrors>(F));
  // The interactive page: every frame's overlays as vectors (review/page.h), for the solve and
  // the comparison solve, and downscaled plates.
  const bool page = options.page, ab = page && bool(inputs.compare_frame_source);
  PageData page_data;
  std::vector<PageSolve> page_solves(ab ? 2 : page ? 1 : 0);
  ProjectOptions page_projection = options.projection;
  page_projection.skin_edges = false;
  page_projection.circle_samples = 64;
  page_projection.edge_step_px = 6.0;
  std::atomic<long long> page_plate_bytes{0};
  if (page) {
    const ReviewFrame first = inputs.frame_source(frames[0]);
    page_data.wire = MakePageWire(first.skin_in_head, inputs.scene.skin_faces, inputs.face_mask,
                                  options.page_wire_vertices);
    page_projection.skin_points = page_data.wire.vertex_ids;
    for (PageSolve& ps : page_solves) {
      ps.records.assign(C, std::vector<std::vector<int16_t>>(F));
      ps.errors.assign(C, std::vector<FrameErrors>(F));
    }
    for (int c = 0; c < C; ++c)
      if (has_plates[c]) MakeDirectories(JoinPath(out.path(), "page", cameras[c]->name));
  }
  std::vector<uint8_t> flagged(F, 0), drawn(F, 0);
  std::vector<FlaggedFrame> flags(F);
  std::atomic<int> images{0};
  const int threads = options.threads > 0 ? options.threads : DefaultThreadCount();
  // Frames go in batches so video frames can be appended in order.
  const int batch = std::max(1, 2 * threads);
  Progress progress("review", F, "frames");
  double render_seconds = 0;
  for (int b0 = 0; b0 < F; b0 += batch) {
    const int b1 = std::min(F, b0 + batch);
    std::vector<std::vector<cv::Mat>> video_frames(b1 - b0, std::vector<cv::Mat>(C));
    const auto t0 = std::chrono::steady_clock::now();
    ParallelFor(b0, b1, threads, [&](int i) {
      const int frame = frames[i];
      const ReviewFrame state = inputs.frame_source(frame);
      std::vector<CameraObservations> obs(C);
      std::vector<FrameErrors> frame_errors(C);
      for (int c = 0; c < C; ++c) {
        obs[c] = ObservationsAt(inputs, cameras[c]->name, frame);
        frame_errors[c] = ComputeErrors(ProjectLandmarks(inputs.scene, state, *cameras[c]), obs[c]);
        errors[c][i] = frame_errors[c];
      }
      flagged[i] = FlagFrame(frame, camera_names, frame_errors, options.thresholds, &flags[i]);
      const bool draw = (i % options.every) == 0 || flagged[i];
      std::vector<cv::Mat> plates(C);
      for (int c = 0; c < C; ++c)
        if (has_plates[c] && (draw || page)) plates[c] = LoadPlateRgb(inputs.plate_path(cameras[c]->name, frame), *cameras[c]);
      if (page) {
        const ReviewFrame compare = ab ? inputs.compare_frame_source(frame) : ReviewFrame();
        for (int c = 0; c < C; ++c) {
          const Camera& cam = *cameras[c];
          page_solves[0].records[c][i] = EncodePageRecord(ProjectFrame(inputs.scene, state, cam, page_projection), obs[c]);
          page_solves[0].errors[c][i] = frame_errors[c];
          if (ab) {
            page_solves[1].records[c][i] =
                EncodePageRecord(ProjectFrame(inputs.scene, compare, cam, page_projection), obs[c]);
            page_solves[1].errors[c][i] = ComputeErrors(ProjectLandmarks(inputs.scene, compare, cam), obs[c]);
          }
          if (!has_plates[c]) continue;
          cv::Mat small;
          cv::resize(plates[c], small,
                     cv::Size(std::max(1, int(std::lround(cam.width * options.page_plate_scale))),
                              std::max(1, int(std::lround(cam.height * options.page_plate_scale)))),
                     0, 0, cv::INTER_AREA);
          std::vector<uint8_t> bytes;
          if (!media::EncodeImage(".jpg", ToBgr8(small), &bytes, {cv::IMWRITE_JPEG_QUALITY, options.page_plate_quality}))
            SINEW_THROW_INPUT() << "review: cannot encode a page plate";
          WriteFileAtomic(JoinPath(out.path(), "page", cam.name + "/" + FrameName(frame, "jpg")),
                          std::string(bytes.begin(), bytes.end()));
          page_plate_bytes += (long long)bytes.size();
        }
      }
      if (!draw) {
        progress.Advance();
        return;
      }
      drawn[i] = 1;
      for (int c = 0; c < C; ++c) {
        const Camera& cam = *cameras[c];
        const ProjectedFrame projected = ProjectFrame(inputs.scene, state, cam, options.projection);
        cv::Mat image = has_plates[c] ? plates[c]
                                      : cv::Mat(cam.height, cam.width, CV_32FC3, cv::Scalar(0.02, 0.02, 0.025));
        DrawOverlay(projected, obs[c], options.style, HeadsUpLine(inputs.shot_name, cam.name, frame, frame_errors[c]),
                    &image);
        WriteOverlay(JoinPath(out.path(), "overlays", cam.name + "/" + FrameName(frame, ext)), ext, image);
        ++images;
        if (writers[c].IsOpened() && (i % options.every) == 0) video_frames[i - b0][c] = ToBgr8(image);
        if (contact_frames.count(frame)) {
          const double scale = double(options.contact_width_px) / cam.width;
          cv::Mat thumb;
          cv::resize(image, thumb, cv::Size(options.contact_width_px, std::max(1, int(std::lround(cam.height * scale)))), 0,
                     0, cv::INTER_AREA);
          std::lock_guard<std::mutex> lock(thumbs_mutex);
          thumbs[{frame, c}] = thumb;
        }
      }
      progress.Advance();
    });
    render_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (int i = b0; i < b1; ++i) {
      for (int c = 0; c < C; ++c) {
        if (!video_frames[i - b0][c].empty()) writers[c].Write(video_frames[i - b0][c]);
      }
    }
  }
  progress.Finish();
  bool video_written = false;
  for (int c = 0; c < C; ++c) {
    if (writers[c].IsOpened()) {
      writers[c].Release();
      video_written = true;
    }
  }
  summary.video_written = video_written;

  // Contact sheet: one row per camera, one column per sampled frame, labelled.
  std::string contact_rel;
  if (options.contact_sheet && !thumbs.empty()) {
    int cell_w = options.contact_width_px, cell_h = 0;
    for (const auto& t : thumbs) cell_h = std::max(cell_h, t.second.rows);
    const int cols = int(contact_frames.size()), pad = 4, label = 18;
    cv::Mat sheet(C * (cell_h + label + pad) + pad, cols * (cell_w + pad) + pad, CV_32FC3, cv::Scalar(0.01, 0.01, 0.01));
    int col = 0;
    for (int frame : contact_frames) {
      for (int c = 0; c < C; ++c) {
        auto it = thumbs.find({frame, c});
        if (it == thumbs.end()) continue;
        const int x = pad + col * (cell_w + pad), y = pad + c * (cell_h + label + pad);
        it->second.copyTo(sheet(cv::Rect(x, y + label, it->second.cols, it->second.rows)));
        TextStyle text;
        text.font_scale = 0.4;
        text.color = {0.9f, 0.9f, 0.9f};
        DrawText(&sheet, cameras[c]->name + "  " + std::to_string(frame), Eigen::Vector2d(x + 2, y + label - 5), text);
      }
      ++col;
    }
    contact_rel = "contact_sheet.png";
    WritePlate(JoinPath(out.path(), contact_rel), sheet);
  }

  // Report data.
  ReportData report;
  report.shot = inputs.shot_name;
  report.fps = inputs.fps;
  report.frames = frames;
  report.cameras = camera_names;
  report.errors = errors;
  report.thresholds = options.thresholds;
  report.contact_sheet = contact_rel;
  report.notes = notes;
  auto slice = [&](const std::vector<ReportCurve>& curves) {
    std::vector<ReportCurve> out_curves;
    for (const ReportCurve& c : curves) {
      ReportCurve s;
      s.name = c.name;
      for (int f : frames) {
        const int row = f - inputs.first_frame;
        s.values.push_back(row >= 0 && row < int(c.values.size()) ? c.values[row] : NAN);
      }
      out_curves.push_back(s);
    }
    return out_curves;
  };
  report.strain = slice(inputs.strain);
  report.jaw = slice(inputs.jaw);
  report.eye = slice(inputs.eye);
  for (int i = 0; i < F; ++i) {
    if (flagged[i]) {
      report.flagged.push_back(flags[i]);
      summary.flagged_frames.push_back(frames[i]);
    }
    if (drawn[i]) {
      for (int c = 0; c < C; ++c) report.overlays[camera_names[c]][frames[i]] = "overlays/" + camera_names[c] + "/" + FrameName(frames[i], ext);
    }
  }
  WriteFileAtomic(JoinPath(out.path(), "report.html"), ReportHtml(report));
  if (page) {
    page_data.shot = inputs.shot_name;
    page_data.fps = inputs.fps;
    page_data.frames = frames;
    page_data.cameras = camera_names;
    for (const Camera* c : cameras) page_data.camera_sizes.push_back({c->width, c->height});
    page_data.markers = int(inputs.scene.marker_names.size());
    page_data.marker_names = inputs.scene.marker_names;
    if (any_plates) page_data.plate_pattern = "page/{camera}/{frame}.jpg";
    page_data.thresholds = options.thresholds;
    page_data.flagged = report.flagged;
    page_solves[0].label = inputs.label;
    page_solves[0].jaw = report.jaw;
    page_solves[0].eye = report.eye;
    if (ab) {
      page_solves[1].label = inputs.compare_label;
      page_solves[1].jaw = slice(inputs.compare_jaw);
      page_solves[1].eye = slice(inputs.compare_eye);
    }
    page_data.solves = std::move(page_solves);
    const std::string html = ReviewPageHtml(page_data);
    WriteFileAtomic(JoinPath(out.path(), "review.html"), html);
    summary.page_path = JoinPath(options.out_dir, "review.html");
    summary.page_bytes = double(html.size());
    summary.page_plate_bytes = double(page_plate_bytes.load());
  }

  summary.frames = F;
  summary.images = images;
  summary.flagged = int(summary.flagged_frames.size());
  summary.images_per_second = render_seconds > 0 ? images / render_seconds : 0;

  // review.json: the numbers behind the report.
  Json j = MakeJsonDocument("sinew.review", 1);
  j["shot"] = inputs.shot_name;
  j["fps"] = inputs.fps;
  j["first_frame"] = f0;
  j["last_frame"] = f1;
  j["every"] = options.every;
  j["cameras"] = camera_names;
  j["layers"] = LayersToString(options.style.layers);
  j["thresholds"] = {{"marker_rms_px", options.thresholds.marker_rms_px},
                     {"pupil_px", options.thresholds.pupil_px},
                     {"teeth_px", options.thresholds.teeth_px}};
  j["images"] = summary.images;
  j["images_per_second"] = summary.images_per_second;
  j["page"] = page ? Json({{"path", "review.html"}, {"bytes", summary.page_bytes},
                           {"plate_bytes", summary.page_plate_bytes}, {"ab", ab}})
                   : Json(nullptr);
  j["video"] = summary.video_written;
  if (!summary.video_note.empty()) j["video_note"] = summary.video_note;
  j["flagged"] = Json::array();
  for (const FlaggedFrame& f : report.flagged) j["flagged"].push_back({{"frame", f.frame}, {"camera", f.camera}, {"reasons", f.reasons}});
  auto num = [](double v) { return v < 0 ? Json(nullptr) : Json(v); };
  j["errors"] = Json::object();
  for (int c = 0; c < C; ++c) {
    Json rows = Json::array();
    for (int i = 0; i < F; ++i) {
      const FrameErrors& e = errors[c][i];
      rows.push_back({{"frame", frames[i]},
                      {"marker_rms_px", num(e.marker_rms_px)},
                      {"marker_max_px", num(e.marker_max_px)},
                      {"markers", e.markers},
                      {"pupil_px", {num(e.pupil_px[0]), num(e.pupil_px[1])}},
                      {"teeth_px", {num(e.teeth_px[0]), num(e.teeth_px[1])}}});
    }
    j["errors"][camera_names[c]] = rows;
  }
  WriteJson(JoinPath(out.path(), "review.json"), j);
  out.Commit();
  summary.report_path = JoinPath(options.out_dir, "report.html");
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew
