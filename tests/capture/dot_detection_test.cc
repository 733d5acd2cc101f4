// Dots joined to a dark neighbour: DetectDots with split_merged lists, beside the whole blob,
// pieces cut at a neck and the blob trimmed of a thin attached line.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "capture/dot_tracker.h"

namespace sinew {
namespace {

constexpr int kSuper = 8;

// A plate drawn 8x super-sampled and box-filtered like the synthetic plates: skin at 0.45, ink
// at 0.035. Shapes are given in plate pixels (pixel centres at integers).
class Plate {
 public:
  Plate(int width, int height) : hi_(height * kSuper, width * kSuper, CV_32F, cv::Scalar(0.45)) {}
  void Disc(const Eigen::Vector2d& c, double radius) {
    cv::circle(hi_, Hi(c), int(std::lround(radius * kSuper * 16)), cv::Scalar(0.035), cv::FILLED,
               cv::LINE_8, 4);
  }
  void Line(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double width) {
    cv::line(hi_, Hi(a), Hi(b), cv::Scalar(0.035), std::max(1, int(std::lround(width * kSuper))),
             cv::LINE_8, 4);
  }
  void Ellipse(const Eigen::Vector2d& c, double major, double minor, double angle_deg) {
    cv::ellipse(
        hi_, Hi(c),
        cv::Size(int(std::lround(major * kSuper * 16)), int(std::lround(minor * kSuper * 16))),
        angle_deg, 0, 360, cv::Scalar(0.035), cv::FILLED, cv::LINE_8, 4);
  }
  cv::Mat Image() const {
    cv::Mat plate;
    cv::resize(hi_, plate, cv::Size(hi_.cols / kSuper, hi_.rows / kSuper), 0, 0, cv::INTER_AREA);
    return plate;
  }

 private:
  static cv::Point Hi(const Eigen::Vector2d& c) {
    return cv::Point(int(std::lround(((c.x() + 0.5) * kSuper - 0.5) * 16)),
                     int(std::lround(((c.y() + 0.5) * kSuper - 0.5) * 16)));
  }
  cv::Mat hi_;
};

DotDetectionOptions SplitOptions() {
  DotDetectionOptions options;
  options.split_merged = true;
  return options;
}

// Distance from c to the nearest listed dot with the given `piece` flag (infinity if none).
double Nearest(const std::vector<Dot>& dots, const Eigen::Vector2d& c, bool piece) {
  double best = std::numeric_limits<double>::infinity();
  for (const Dot& d : dots) {
    if (d.piece == piece) best = std::min(best, (d.center_px - c).norm());
  }
  return best;
}

TEST(DotDetection, DiscWithAThinLineAttachedIsTrimmed) {
  // A dot 4.4 px in radius touching a crease 1.5 px wide and 14 px long: no neck separates them
  // (the line is too thin to hold a peak), and the whole blob's centroid is pulled along the line.
  Plate plate(64, 48);
  const Eigen::Vector2d centre(24.3, 23.6);
  plate.Disc(centre, 4.4);
  plate.Line(centre + Eigen::Vector2d(3.0, -3.0), centre + Eigen::Vector2d(13.0, -12.5), 1.5);
  const std::vector<Dot> dots = DetectDots(SplitOptions(), plate.Image());
  EXPECT_GT(Nearest(dots, centre, false), 1.0) << "the whole blob should be biased by the line";
  EXPECT_LT(Nearest(dots, centre, true), 0.3);
  // Without split_merged only the biased whole is listed.
  for (const Dot& d : DetectDots(DotDetectionOptions(), plate.Image())) EXPECT_FALSE(d.piece);
}

TEST(DotDetection, TwoDotsAtANeckAreCut) {
  Plate plate(64, 48);
  const Eigen::Vector2d a(22.2, 24.1), b(29.6, 24.7);
  plate.Disc(a, 3.6);
  plate.Disc(b, 3.6);
  const std::vector<Dot> dots = DetectDots(SplitOptions(), plate.Image());
  EXPECT_LT(Nearest(dots, a, true), 0.35);
  EXPECT_LT(Nearest(dots, b, true), 0.35);
}

TEST(DotDetection, RoundAndEllipticDotsListNoPieces) {
  // A dot alone, round or foreshortened, is listed once: a trimmed copy would be a second
  // detection at the same place for the tracker to choose between.
  Plate plate(96, 48);
  plate.Disc(Eigen::Vector2d(20.4, 22.7), 3.8);
  plate.Ellipse(Eigen::Vector2d(52.5, 24.5), 4.4, 2.0, 30.0);  // axis ratio 0.45
  // A dot seen nearly edge-on: a sliver whose tapered ends an opening would cut off.
  plate.Ellipse(Eigen::Vector2d(78.3, 23.8), 5.5, 1.1, -55.0);
  DotDetectionOptions options = SplitOptions();
  options.min_axis_ratio = 0.1;  // the tracker's relaxed pass goes down to 0.08
  const std::vector<Dot> dots = DetectDots(options, plate.Image());
  ASSERT_EQ(dots.size(), 3u);
  for (const Dot& d : dots) EXPECT_FALSE(d.piece) << d.center_px.transpose();
}

}  // namespace
}  // namespace sinew
