// The OpenCV line plots behind every --plot output: sizes, curves inside the plot area, dashes, log axes,
// degenerate ranges, channel colours and histograms.
#include "hdrslam/util/plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace hdrslam {
namespace {

// A colour no axis, grid, text or default channel colour uses (RGB).
const cv::Scalar kMagenta(255, 0, 255);

// Pixels exactly of `colour` (anti-aliased edges blend, the core of a 2-px line does not).
cv::Mat ColourMask(const cv::Mat& image, const cv::Scalar& colour) {
  cv::Mat mask;
  cv::inRange(image, colour, colour, mask);
  return mask;
}

PlotSeries Series(std::vector<double> x, std::vector<double> y, bool dashed = false) {
  PlotSeries s;
  s.label = "curve";
  s.x = std::move(x);
  s.y = std::move(y);
  s.colour = kMagenta;
  s.dashed = dashed;
  return s;
}

PlotPanel Panel(std::vector<PlotSeries> series, bool log_y = false) {
  return PlotPanel{"title", "x", "y", log_y, std::move(series)};
}

TEST(RenderPlot, ReturnsTheRequestedSizeAsWhiteRgb) {
  const cv::Mat one = RenderPlot({Panel({})});
  EXPECT_EQ(one.type(), CV_8UC3);
  EXPECT_EQ(one.cols, 640);
  EXPECT_EQ(one.rows, 480);
  const cv::Mat two = RenderPlot({Panel({}), Panel({})}, 300, 200);
  EXPECT_EQ(two.cols, 600);
  EXPECT_EQ(two.rows, 200);
  // Mostly white background; an empty panel still has its frame and labels.
  const cv::Mat white = ColourMask(two, cv::Scalar(255, 255, 255));
  EXPECT_GT(cv::countNonZero(white), 0.8 * two.total());
  EXPECT_LT(cv::countNonZero(white), static_cast<int>(two.total()));
  // No panels: one blank panel's worth of canvas.
  const cv::Mat none = RenderPlot({});
  EXPECT_EQ(none.cols, 640);
}

TEST(RenderPlot, DrawsTheCurveInsideThePlotArea) {
  // The diagonal y = x over [0, 1]: its pixels run from the lower left to the upper right of the area.
  std::vector<double> x, y;
  for (int i = 0; i <= 100; ++i) x.push_back(i / 100.0), y.push_back(i / 100.0);
  const cv::Mat image = RenderPlot({Panel({Series(x, y)})});
  const cv::Mat mask = ColourMask(image, kMagenta);
  // The plot area is 550 x 385 px; the diagonal is ~680 px long, the legend swatch 24 px.
  EXPECT_GT(cv::countNonZero(mask), 600);
  // Left half of the area: curve low (large row); right half: high (small row). Legend (top left) excluded.
  double low_rows = 0, low_count = 0, high_rows = 0, high_count = 0;
  for (int r = 80; r < image.rows; ++r) {
    for (int c = 0; c < image.cols; ++c) {
      if (!mask.at<std::uint8_t>(r, c)) continue;
      if (c < 200) low_rows += r, ++low_count;
      if (c > 500) high_rows += r, ++high_count;
    }
  }
  ASSERT_GT(low_count, 0);
  ASSERT_GT(high_count, 0);
  EXPECT_GT(low_rows / low_count, 300);
  EXPECT_LT(high_rows / high_count, 200);
  EXPECT_EQ(cv::countNonZero(mask(cv::Rect(0, 0, 60, image.rows))), 0);  // nothing left of the axis
}

TEST(RenderPlot, SecondPanelGetsItsOwnCurve) {
  std::vector<double> x = {0, 1, 2}, y = {1, 2, 3};
  const cv::Mat image = RenderPlot({Panel({}), Panel({Series(x, y)})});
  const cv::Mat mask = ColourMask(image, kMagenta);
  EXPECT_EQ(cv::countNonZero(mask(cv::Rect(0, 0, 640, 480))), 0);
  EXPECT_GT(cv::countNonZero(mask(cv::Rect(640, 0, 640, 480))), 300);
}

TEST(RenderPlot, DashedCurvesCoverAboutHalfAsMuch) {
  std::vector<double> x, y;
  for (int i = 0; i <= 120; ++i) x.push_back(i), y.push_back(0.5 * i);
  PlotSeries solid = Series(x, y), dashed = Series(x, y, true);
  solid.label.clear();
  dashed.label.clear();
  const int solid_px = cv::countNonZero(ColourMask(RenderPlot({Panel({solid})}), kMagenta));
  const int dashed_px = cv::countNonZero(ColourMask(RenderPlot({Panel({dashed})}), kMagenta));
  EXPECT_GT(dashed_px, 0.3 * solid_px);
  EXPECT_LT(dashed_px, 0.7 * solid_px);
}

TEST(RenderPlot, LogAxisSkipsNonPositiveAndNonFiniteValues) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> x, y;
  for (int i = 0; i <= 100; ++i) {
    x.push_back(i);
    y.push_back(i % 10 == 0 ? 0.0 : i % 10 == 5 ? -1.0 : std::pow(10.0, i / 25.0));
  }
  y[3] = nan;
  y[7] = inf;
  PlotSeries s = Series(x, y);
  s.label.clear();
  const cv::Mat image = RenderPlot({Panel({s}, true)});
  EXPECT_EQ(image.cols, 640);
  EXPECT_GT(cv::countNonZero(ColourMask(image, kMagenta)), 300);
  // The same series on a linear axis still renders (NaN/inf skipped there too).
  EXPECT_GT(cv::countNonZero(ColourMask(RenderPlot({Panel({s}, false)}), kMagenta)), 100);
  // Only non-positive values on a log axis: nothing to draw, but no crash and a normal canvas.
  PlotSeries zeros = Series({0, 1, 2}, {0.0, -1.0, 0.0});
  zeros.label.clear();
  const cv::Mat empty = RenderPlot({Panel({zeros}, true)});
  EXPECT_EQ(empty.rows, 480);
  EXPECT_EQ(cv::countNonZero(ColourMask(empty, kMagenta)), 0);
}

TEST(RenderPlot, DegenerateRangesDoNotCrash) {
  // One point, constant curve, mismatched x/y lengths.
  EXPECT_EQ(RenderPlot({Panel({Series({1.0}, {2.0})})}).cols, 640);
  const cv::Mat flat = RenderPlot({Panel({Series({0, 1, 2, 3}, {5, 5, 5, 5})})});
  EXPECT_GT(cv::countNonZero(ColourMask(flat, kMagenta)), 300);
  EXPECT_EQ(RenderPlot({Panel({Series({0, 1, 2, 3, 4}, {1, 2})})}, 320, 240).rows, 240);
  // A range below the values' floating-point resolution (e.g. Unix timestamps): ticks must still end.
  const double t = 1e10;
  EXPECT_EQ(RenderPlot({Panel({Series({t, std::nextafter(t, 2 * t)}, {t, std::nextafter(t, 2 * t)})})}).cols, 640);
}

TEST(ChannelColour, RgbChannelsAreDistinctAndClamped) {
  EXPECT_NE(ChannelColour(0), ChannelColour(1));
  EXPECT_NE(ChannelColour(1), ChannelColour(2));
  EXPECT_GT(ChannelColour(0)[0], ChannelColour(0)[2]);  // red is red in RGB order
  EXPECT_GT(ChannelColour(2)[2], ChannelColour(2)[0]);
  EXPECT_EQ(ChannelColour(7), ChannelColour(2));
  EXPECT_EQ(ChannelColour(-1), ChannelColour(0));
}

TEST(HistogramSeries, StepsOverEqualBinsWithTheOverflowInTheLast) {
  // Values 0.5, 1.5, 1.6 and 9 (beyond the range) in 2 bins over [0, 2]; NaN skipped.
  const PlotSeries series = HistogramSeries({0.5, 1.5, 1.6, 9.0, std::nan("")}, 2, 2.0, "h");
  ASSERT_EQ(series.x.size(), 4u);
  EXPECT_EQ(series.x, (std::vector<double>{0.0, 1.0, 1.0, 2.0}));
  EXPECT_EQ(series.y, (std::vector<double>{0.25, 0.25, 0.75, 0.75}));
  // max_value <= 0: the range ends at the largest value.
  EXPECT_EQ(HistogramSeries({1.0, 4.0}, 4, 0.0, "h").x.back(), 4.0);
}

}  // namespace
}  // namespace hdrslam
