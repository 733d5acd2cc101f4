#include "review/draw.h"

#include <gtest/gtest.h>

#include <cmath>

namespace sinew {
namespace {

const Eigen::Vector3f kRed(1, 0, 0);

cv::Mat Black(int rows = 100, int cols = 120) {
  return cv::Mat(rows, cols, CV_32FC3, cv::Scalar::all(0));
}
float Red(const cv::Mat& image, int x, int y) { return image.at<cv::Vec3f>(y, x)[0]; }

StrokeStyle RedStroke(double width_px = 1.0) {
  StrokeStyle style;
  style.color = kRed;
  style.width_px = width_px;
  return style;
}

TEST(Draw, LineCoversItsPixels) {
  cv::Mat image = Black();
  DrawLine(&image, {5.5, 10.5}, {30.5, 10.5}, RedStroke());
  EXPECT_FLOAT_EQ(Red(image, 15, 10), 1.0f);
  EXPECT_EQ(image.at<cv::Vec3f>(10, 15)[1], 0.0f);  // only the red channel
  EXPECT_EQ(Red(image, 15, 9), 0.0f);
  EXPECT_EQ(Red(image, 15, 11), 0.0f);
  EXPECT_EQ(Red(image, 40, 10), 0.0f);
  // Between rows: anti-aliased over the two rows it straddles.
  DrawLine(&image, {5.5, 50.0}, {30.5, 50.0}, RedStroke());
  EXPECT_NEAR(Red(image, 15, 49), 0.5f, 1e-6);
  EXPECT_NEAR(Red(image, 15, 50), 0.5f, 1e-6);
}

TEST(Draw, DashPattern) {
  cv::Mat image = Black();
  StrokeStyle style = RedStroke();
  style.dash_px = {10, 10};
  DrawLine(&image, {0.5, 10.5}, {100.5, 10.5}, style);
  EXPECT_FLOAT_EQ(Red(image, 5, 10), 1.0f);
  EXPECT_EQ(Red(image, 15, 10), 0.0f);
  EXPECT_FLOAT_EQ(Red(image, 25, 10), 1.0f);
  EXPECT_EQ(Red(image, 35, 10), 0.0f);
  // The pattern continues across polyline vertices: 5 px + 5 px make one dash.
  cv::Mat poly = Black();
  DrawPolyline(&poly, {{0.5, 20.5}, {5.5, 20.5}, {5.5, 40.5}}, false, style);
  EXPECT_FLOAT_EQ(Red(poly, 5, 23), 1.0f);
  EXPECT_EQ(Red(poly, 5, 30), 0.0f);
  EXPECT_FLOAT_EQ(Red(poly, 5, 37), 1.0f);
}

TEST(Draw, DiscAreaAndOpacity) {
  cv::Mat image = Black();
  FillDisc(&image, {50.3, 40.8}, 10.0, kRed);
  double sum = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) sum += Red(image, x, y);
  }
  EXPECT_NEAR(sum, M_PI * 100, M_PI * 100 * 0.01);
  EXPECT_FLOAT_EQ(Red(image, 50, 40), 1.0f);
  cv::Mat half = Black();
  FillDisc(&half, {50, 40}, 5.0, kRed, 0.5);
  EXPECT_NEAR(Red(half, 50, 40), 0.5f, 1e-6);
}

TEST(Draw, CircleAndEllipseOutlines) {
  cv::Mat image = Black();
  DrawCircle(&image, {60.5, 50.5}, 20.0, RedStroke(2.0));
  EXPECT_EQ(Red(image, 60, 50), 0.0f);
  EXPECT_GT(Red(image, 80, 50), 0.9f);
  EXPECT_GT(Red(image, 60, 30), 0.9f);
  EXPECT_GT(Red(image, 60 - 14, 50 - 14), 0.5f);  // on the 45 degree diagonal
  cv::Mat ellipse = Black();
  DrawEllipse(&ellipse, {60.5, 50.5}, {30.0, 10.0}, M_PI / 2, RedStroke(2.0));  // tall
  EXPECT_GT(Red(ellipse, 60, 20), 0.9f);
  EXPECT_GT(Red(ellipse, 70, 50), 0.9f);
  EXPECT_EQ(Red(ellipse, 90, 50), 0.0f);
}

TEST(Draw, PolylineJointsCompositeOnce) {
  cv::Mat image = Black();
  StrokeStyle style = RedStroke(3.0);
  style.opacity = 0.5;
  DrawPolyline(&image, {{10.5, 10.5}, {50.5, 10.5}, {50.5, 60.5}}, false, style);
  EXPECT_NEAR(Red(image, 50, 10), 0.5f, 1e-6);
  EXPECT_NEAR(Red(image, 30, 10), 0.5f, 1e-6);
}

TEST(Draw, OffScreenAndDegenerateInputs) {
  cv::Mat image = Black();
  DrawLine(&image, {-1e12, -5e11}, {-1e12, 5e11}, RedStroke());  // far to the left
  StrokeStyle dashed = RedStroke();
  dashed.dash_px = {3, 2};
  DrawLine(&image, {-1e9, 1e9}, {-1e9 + 5, 1e9}, dashed);
  FillDisc(&image, {NAN, 5}, 3, kRed);
  DrawCircle(&image, {5, 5}, INFINITY, RedStroke());
  EXPECT_EQ(cv::norm(image, cv::NORM_INF), 0.0);
  // A long dashed line from far away still draws its on-screen part.
  DrawLine(&image, {-1e7, 20.5}, {60.5, 20.5}, dashed);
  EXPECT_GT(cv::sum(image)[0], 10.0);
}

TEST(Draw, Text) {
  cv::Mat image = Black();
  TextStyle style;
  style.color = kRed;
  DrawText(&image, "sinew 42", {5, 30}, style);
  double sum = 0, outside = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      sum += Red(image, x, y);
      if (y > 40 || y < 10) outside += Red(image, x, y);
    }
  }
  EXPECT_GT(sum, 20.0);
  EXPECT_EQ(outside, 0.0);
  // Anti-aliased: some partial coverage.
  bool partial = false;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x)
      partial |= Red(image, x, y) > 0.05f && Red(image, x, y) < 0.95f;
  }
  EXPECT_TRUE(partial);
}

}  // namespace
}  // namespace sinew
