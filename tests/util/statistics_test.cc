#include "hdrslam/util/statistics.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace hdrslam {
namespace {

TEST(StatisticsTest, MedianOfOddAndEvenCounts) {
  EXPECT_EQ(Median(std::vector<double>{5, 1, 3}), 3.0);
  EXPECT_EQ(Median(std::vector<double>{4, 1, 3, 2}), 2.5);  // the mean of the two middle values
  EXPECT_EQ(Median(std::vector<int>{7}), 7.0);
  EXPECT_TRUE(std::isnan(Median(std::vector<float>{})));
}

TEST(StatisticsTest, PercentileIsTheNearestRank) {
  const std::vector<float> values{10, 20, 30, 40, 50, 60, 70, 80, 90, 100};
  EXPECT_EQ(Percentile(values, 0), 10.0);   // rank 1 at least
  EXPECT_EQ(Percentile(values, 10), 10.0);  // ceil(0.1 * 10) = 1
  EXPECT_EQ(Percentile(values, 11), 20.0);
  EXPECT_EQ(Percentile(values, 50), 50.0);  // the lower middle value, unlike Median's 55
  EXPECT_EQ(Percentile(values, 90), 90.0);
  EXPECT_EQ(Percentile(values, 100), 100.0);
  EXPECT_EQ(Percentile(values, 250), 100.0);  // clamped
  EXPECT_TRUE(std::isnan(Percentile(std::vector<double>{}, 50)));
}

TEST(StatisticsTest, InputIsNotReordered) {
  const std::vector<double> values{3, 1, 2};
  Median(values);
  Percentile(values, 90);
  EXPECT_EQ(values, (std::vector<double>{3, 1, 2}));
}

TEST(StatisticsTest, RobustSigmaEstimatesTheNormalSigmaAndIgnoresOutliers) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(5.0, 2.0);
  std::vector<double> values(20000);
  for (double& v : values) v = normal(rng);
  // The MAD's standard error for n normal samples is about 1.17 sigma / sqrt(n) = 0.017 here; 0.08 is 4.8 of it.
  EXPECT_NEAR(RobustSigma(values), 2.0, 0.08);
  for (int i = 0; i < 2000; ++i) values[i] = 1e6;  // 10% gross outliers move it by a fraction of sigma only
  EXPECT_NEAR(RobustSigma(values), 2.0, 0.4);
  EXPECT_TRUE(std::isnan(RobustSigma(std::vector<double>{})));
}

TEST(StatisticsTest, WeightedMedianReachesHalfTheWeight) {
  EXPECT_EQ(WeightedMedian(std::vector<std::pair<float, float>>{{1, 1}, {2, 1}, {3, 1}}), 2.0);
  EXPECT_EQ(WeightedMedian(std::vector<std::pair<float, float>>{{3, 1}, {1, 5}, {2, 1}}), 1.0);
  EXPECT_EQ(WeightedMedian(std::vector<std::pair<float, float>>{{1, 1}, {2, 1}}), 1.0);  // first to reach half
  EXPECT_EQ(WeightedMedian(std::vector<std::pair<double, double>>{{1, 0}, {9, 2}}), 9.0);
  EXPECT_TRUE(std::isnan(WeightedMedian(std::vector<std::pair<double, double>>{{1, 0}})));
}

// The selection against the definition (sort, then the first value whose running weight reaches half), on
// values with many ties and weights that are small integers or 0, so that every weight sum is exact in double
// and the two must agree exactly, whatever the order they sum in.
TEST(StatisticsTest, WeightedMedianMatchesTheSortedDefinition) {
  std::mt19937 rng(22);
  for (int trial = 0; trial < 400; ++trial) {
    const int n = 1 + static_cast<int>(rng() % (trial < 200 ? 12 : 3000));
    const int distinct = 1 + static_cast<int>(rng() % 40);
    std::vector<std::pair<float, float>> values(static_cast<std::size_t>(n));
    for (auto& [value, weight] : values) {
      value = static_cast<float>(static_cast<int>(rng() % distinct)) * 0.25f - 3.0f;
      weight = static_cast<float>(rng() % 5);  // 0 to 4
    }
    std::vector<std::pair<float, float>> sorted = values;
    std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    double total = 0.0;
    for (const auto& v : sorted) total += v.second;
    if (total == 0.0) {
      EXPECT_TRUE(std::isnan(WeightedMedian(values)));
      continue;
    }
    double cumulative = 0.0, expected = sorted.back().first;
    for (const auto& [value, weight] : sorted) {
      cumulative += weight;
      if (cumulative >= 0.5 * total) {
        expected = value;
        break;
      }
    }
    ASSERT_EQ(WeightedMedian(values), expected) << "trial " << trial << ", " << n << " values";
  }
}

}  // namespace
}  // namespace hdrslam
