// The analytic response curves are the ground truth of every CRF test and benchmark, so their inverses must be
// exact; InverseResponse must reject unusable tables with a message that says which row and level is wrong.
#include "hdrslam/radiometry/response_models.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "hdrslam/radiometry/response.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;

const char* const kBuiltinNames[] = {"s-curve", "gamma-knee", "compressive", "srgb", "film"};

std::string ErrorOf(const InverseResponse::Table& table, int lo, int hi) {
  try {
    InverseResponse response(table, lo, hi);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected hdrslam::Error";
  return {};
}

InverseResponse::Table LinearTable() {
  InverseResponse::Table table{};
  for (auto& row : table)
    for (int i = 0; i < InverseResponse::kLevels; ++i) row[i] = i;
  return table;
}

// Every shape, including the built-in parameters and the linear curve, over (0, 1).
std::vector<ResponseCurve> AllCurves() {
  std::vector<ResponseCurve> curves;
  for (const char* name : kBuiltinNames)
    for (const ResponseCurve& curve : BuiltinResponseModel(name).channels) curves.push_back(curve);
  ResponseCurve linear;
  linear.shape = ResponseShape::kLinear;
  linear.a = 3.0;
  curves.push_back(linear);
  return curves;
}

TEST(ResponseCurve, ForwardInvertsInverseOverTheOpenUnitInterval) {
  for (const ResponseCurve& curve : AllCurves()) {
    SCOPED_TRACE(ToString(curve.shape));
    for (int k = 1; k < 1000; ++k) {
      const double y = k / 1000.0;
      const double x = curve.Inverse(y);
      ASSERT_TRUE(std::isfinite(x)) << "y " << y;
      ASSERT_GT(x, 0.0) << "y " << y;
      // Relative 1e-12 would be round-off only; 1e-10 leaves room for pow/log1p/expm1 near the ends.
      EXPECT_NEAR(curve.Forward(x), y, 1e-10) << "y " << y;
    }
    EXPECT_EQ(curve.Inverse(0.0), 0.0);
    EXPECT_EQ(curve.Forward(0.0), 0.0);
  }
}

TEST(ResponseCurve, ForwardAndInverseAreStrictlyIncreasing) {
  for (const ResponseCurve& curve : AllCurves()) {
    SCOPED_TRACE(ToString(curve.shape));
    double previous_x = curve.Inverse(0.0);
    for (int k = 1; k < 1000; ++k) {
      const double x = curve.Inverse(k / 1000.0);
      EXPECT_GT(x, previous_x) << "y " << k / 1000.0;
      previous_x = x;
    }
    // Forward over exposures up to where the curve is clipped or within 1e-3 of its asymptote.
    double previous_y = 0.0;
    const double x_top = curve.Inverse(0.999);
    for (int k = 1; k <= 1000; ++k) {
      const double y = curve.Forward(x_top * k / 1000.0);
      EXPECT_GT(y, previous_y) << "x " << x_top * k / 1000.0;
      EXPECT_LE(y, 1.0);
      previous_y = y;
    }
  }
}

TEST(ResponseCurve, UnboundedCurvesHaveInfiniteInverseAtTheTop) {
  for (const char* name : {"s-curve", "gamma-knee", "film"}) {
    const ResponseCurve curve = BuiltinResponseModel(name).channels[1];
    EXPECT_EQ(curve.Inverse(1.0), std::numeric_limits<double>::infinity()) << name;
  }
  const ResponseCurve compressive = BuiltinResponseModel("compressive").channels[1];
  EXPECT_TRUE(std::isfinite(compressive.Inverse(1.0)));
  EXPECT_NEAR(compressive.Forward(compressive.Inverse(1.0)), 1.0, 1e-12);
}

TEST(ResponseCurve, ShapeNamesRoundTripAndUnknownNamesAreListed) {
  for (auto shape : {ResponseShape::kSCurve, ResponseShape::kGammaKnee, ResponseShape::kCompressive,
                     ResponseShape::kSrgb, ResponseShape::kLinear, ResponseShape::kFilm})
    EXPECT_EQ(ResponseShapeFromString(ToString(shape)), shape);
  try {
    ResponseShapeFromString("filmic");
    ADD_FAILURE() << "expected hdrslam::Error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'filmic'"));
    EXPECT_THAT(e.what(), HasSubstr("gamma-knee"));
  }
}

TEST(CameraResponseModel, ToInverseResponseIsNormalisedNonDecreasingAndSamplesTheInverse) {
  for (const char* name : kBuiltinNames) {
    SCOPED_TRACE(name);
    const CameraResponseModel model = BuiltinResponseModel(name);
    for (const auto& [lo, hi] : {std::pair{1, 254}, std::pair{3, 240}}) {
      const InverseResponse response = model.ToInverseResponse(lo, hi);
      EXPECT_EQ(response.valid_min(), lo);
      EXPECT_EQ(response.valid_max(), hi);
      for (int c = 0; c < 3; ++c) {
        EXPECT_DOUBLE_EQ(response(c, hi), 1.0);
        EXPECT_EQ(response(c, 0), 0.0);
        const double top = model.channels[c].Inverse(hi / 255.0);
        for (int i = 1; i < 256; ++i) {
          EXPECT_GE(response(c, i), response(c, i - 1)) << "channel " << c << " level " << i;
          // Below the top the table is exactly the sampled continuous inverse (levels 255 may be clamped).
          if (i <= 254) {
            EXPECT_NEAR(response(c, i), model.channels[c].Inverse(i / 255.0) / top, 1e-12);
          }
        }
        EXPECT_TRUE(std::isfinite(response(c, 255)));
      }
    }
  }
}

TEST(CameraResponseModel, BuiltinChannelsDifferByAFewPercent) {
  const InverseResponse response = BuiltinResponseModel("s-curve").ToInverseResponse();
  // R and B are different curves from G, but not wildly so (the spread is 3-4% in contrast).
  const double r = response(0, 64), g = response(1, 64), b = response(2, 64);
  EXPECT_NE(r, g);
  EXPECT_NE(b, g);
  EXPECT_NEAR(r / g, 1.0, 0.3);
  EXPECT_NEAR(b / g, 1.0, 0.3);
}

// Reference values of the sRGB decoding function (IEC 61966-2-1), independent of the implementation.
TEST(InverseResponse, SrgbMatchesTheStandardAtKnownLevels) {
  const InverseResponse srgb = InverseResponse::Srgb();
  EXPECT_EQ(srgb.valid_min(), 1);
  EXPECT_EQ(srgb.valid_max(), 254);
  const double top = 0.991102097;  // sRGB decode of 254/255
  struct Known {
    int level;
    double linear;
  };
  for (const Known& known : {Known{0, 0.0}, Known{10, 0.003035270}, Known{64, 0.051269458},
                             Known{128, 0.215860500}, Known{200, 0.577580440}, Known{255, 1.0}}) {
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(srgb(c, known.level), known.linear / top, 1e-7) << "level " << known.level;
  }
  EXPECT_DOUBLE_EQ(srgb(1, 254), 1.0);
  EXPECT_TRUE(srgb.IsValidLevel(1));
  EXPECT_TRUE(srgb.IsValidLevel(254));
  EXPECT_FALSE(srgb.IsValidLevel(0));
  EXPECT_FALSE(srgb.IsValidLevel(255));
  // The default-constructed response is the sRGB assumption.
  EXPECT_EQ(InverseResponse().table(), srgb.table());
}

TEST(InverseResponse, NormalizedScalesEachRowToOneAtTheTop) {
  InverseResponse::Table table = LinearTable();
  for (int i = 0; i < 256; ++i) table[2][i] *= 3.0;
  const InverseResponse response = InverseResponse(table, 2, 200).Normalized();
  for (int c = 0; c < 3; ++c) {
    EXPECT_DOUBLE_EQ(response(c, 200), 1.0);
    EXPECT_DOUBLE_EQ(response(c, 100), 0.5);
  }
}

TEST(InverseResponse, ValidateAcceptsAGoodTable) {
  EXPECT_EQ(InverseResponse::Validate(LinearTable(), 1, 254), "");
  EXPECT_EQ(InverseResponse::Validate(LinearTable(), 0, 255), "");
}

TEST(InverseResponse, ValidateNamesTheRowAndLevelOfNanNegativeAndDecreasingValues) {
  InverseResponse::Table table = LinearTable();
  table[1][17] = std::nan("");
  std::string problem = InverseResponse::Validate(table, 1, 254);
  EXPECT_THAT(problem, HasSubstr("row G"));
  EXPECT_THAT(problem, HasSubstr("level 17"));
  EXPECT_THAT(ErrorOf(table, 1, 254), HasSubstr("row G"));

  table = LinearTable();
  table[0][3] = std::numeric_limits<double>::infinity();
  EXPECT_THAT(InverseResponse::Validate(table, 1, 254), HasSubstr("row R has a non-finite"));

  table = LinearTable();
  table[2][0] = -1.0;
  problem = InverseResponse::Validate(table, 1, 254);
  EXPECT_THAT(problem, HasSubstr("row B"));
  EXPECT_THAT(problem, HasSubstr("negative"));

  table = LinearTable();
  table[2][17] = 15.0;  // below level 16's value
  problem = InverseResponse::Validate(table, 1, 254);
  EXPECT_THAT(problem, HasSubstr("row B"));
  EXPECT_THAT(problem, HasSubstr("not non-decreasing at level 17"));
  const std::string message = ErrorOf(table, 1, 254);
  EXPECT_THAT(message, HasSubstr("invalid inverse response"));
  EXPECT_THAT(message, HasSubstr("row B"));
}

TEST(InverseResponse, ValidateRejectsEmptyOrOutOfBoundsRangesAndAZeroTop) {
  for (const auto& [lo, hi] : {std::pair{100, 100}, std::pair{200, 100}, std::pair{-1, 254}, std::pair{1, 256}}) {
    const std::string problem = InverseResponse::Validate(LinearTable(), lo, hi);
    EXPECT_THAT(problem, HasSubstr(fmt::format("valid range [{}, {}]", lo, hi)));
    EXPECT_THAT(ErrorOf(LinearTable(), lo, hi), HasSubstr("valid range"));
  }
  InverseResponse::Table table = LinearTable();
  for (int i = 0; i <= 50; ++i) table[1][i] = 0.0;
  EXPECT_THAT(InverseResponse::Validate(table, 1, 50), HasSubstr("row G is zero at the top valid level"));
}

// Issue 19: a constant CRF (every value 1) passed every check; a curve must increase over the valid range.
TEST(InverseResponse, ValidateRejectsACurveWithoutIncreaseOverTheValidRange) {
  InverseResponse::Table table = LinearTable();
  table[2].fill(1.0);
  EXPECT_THAT(InverseResponse::Validate(table, 1, 254), HasSubstr("row B does not increase over the valid range"));
  EXPECT_THAT(ErrorOf(table, 1, 254), HasSubstr("row B does not increase"));
  // Flat inside [LO, HI], rising outside it: as useless.
  table = LinearTable();
  for (int i = 10; i <= 200; ++i) table[0][i] = table[0][10];
  EXPECT_THAT(InverseResponse::Validate(table, 10, 200), HasSubstr("row R does not increase"));
  EXPECT_EQ(InverseResponse::Validate(table, 1, 254), "");
}

TEST(InverseResponse, ChannelNames) {
  EXPECT_STREQ(ChannelName(0), "R");
  EXPECT_STREQ(ChannelName(1), "G");
  EXPECT_STREQ(ChannelName(2), "B");
  EXPECT_STREQ(ChannelName(3), "?");
}

}  // namespace
}  // namespace hdrslam
