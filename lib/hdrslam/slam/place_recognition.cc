#include "hdrslam/slam/place_recognition.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

bool PlaceRecognitionOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(PlaceRecognitionOptions, width, 8);
  HDRSLAM_CHECK_OPTION_GE(PlaceRecognitionOptions, height, 8);
  HDRSLAM_CHECK_OPTION_GT(PlaceRecognitionOptions, num_ferns, 0);
  HDRSLAM_CHECK_OPTION_GT(PlaceRecognitionOptions, tests_per_fern, 0);
  HDRSLAM_CHECK_OPTION_LE(PlaceRecognitionOptions, tests_per_fern, 8);
  HDRSLAM_CHECK_OPTION_FINITE_GT(PlaceRecognitionOptions, min_depth_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(PlaceRecognitionOptions, max_depth_m, min_depth_m);
  HDRSLAM_CHECK_OPTION_FINITE_GT(PlaceRecognitionOptions, log_radiance_range, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(PlaceRecognitionOptions, min_similarity, 0);
  HDRSLAM_CHECK_OPTION_LE(PlaceRecognitionOptions, min_similarity, 1);
  HDRSLAM_CHECK_OPTION_GT(PlaceRecognitionOptions, max_candidates, 0);
  return true;
}

cv::Mat PlaceImage(const Frame& frame, int width, int height) {
  const cv::Mat& depth = frame.levels[0].depth;
  HDRSLAM_CHECK(!depth.empty() && depth.type() == CV_32F && frame.radiance.type() == CV_32FC3 &&
                    frame.radiance.size() == depth.size(),
                "place recognition: frame {} has no depth or radiance of matching size", frame.index);
  // Block means over the valid pixels: depth > 0, radiance > 0 in every channel (log2 per channel).
  cv::Mat depth_valid = depth > 0;
  cv::Mat log_rgb(depth.size(), CV_32FC3, cv::Scalar::all(0));
  cv::Mat colour_valid(depth.size(), CV_8U, cv::Scalar(0));
  double luminance_sum = 0;
  long count = 0;
  for (int y = 0; y < depth.rows; ++y) {
    const cv::Vec3f* radiance = frame.radiance.ptr<cv::Vec3f>(y);
    cv::Vec3f* out = log_rgb.ptr<cv::Vec3f>(y);
    std::uint8_t* valid = colour_valid.ptr<std::uint8_t>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const cv::Vec3f& r = radiance[x];
      if (!(r[0] > 0 && r[1] > 0 && r[2] > 0)) continue;
      out[x] = cv::Vec3f(std::log2(r[0]), std::log2(r[1]), std::log2(r[2]));
      luminance_sum += std::log2(0.2126f * r[0] + 0.7152f * r[1] + 0.0722f * r[2]);
      ++count;
      valid[x] = 255;
    }
  }
  const float mean_log = count > 0 ? static_cast<float>(luminance_sum / count) : 0.0f;
  cv::Mat depth_mean, depth_weight, rgb_mean, rgb_weight;
  const cv::Size size(width, height);
  cv::Mat depth_mask, colour_mask;
  depth_valid.convertTo(depth_mask, CV_32F, 1.0 / 255);
  colour_valid.convertTo(colour_mask, CV_32F, 1.0 / 255);
  cv::resize(depth, depth_mean, size, 0, 0, cv::INTER_AREA);
  cv::resize(depth_mask, depth_weight, size, 0, 0, cv::INTER_AREA);
  cv::resize(log_rgb, rgb_mean, size, 0, 0, cv::INTER_AREA);
  cv::resize(colour_mask, rgb_weight, size, 0, 0, cv::INTER_AREA);
  cv::Mat image(size, CV_32FC4);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      cv::Vec4f& out = image.at<cv::Vec4f>(y, x);
      const float dw = depth_weight.at<float>(y, x), cw = rgb_weight.at<float>(y, x);
      out[0] = dw >= 0.5f ? depth_mean.at<float>(y, x) / dw : NAN;
      const cv::Vec3f& c = rgb_mean.at<cv::Vec3f>(y, x);
      for (int k = 0; k < 3; ++k) out[k + 1] = cw >= 0.5f ? c[k] / cw - mean_log : NAN;
    }
  return image;
}

FernDatabase::FernDatabase(const PlaceRecognitionOptions& options) : options_(options) {
  options_.Check();
  std::mt19937 rng(options_.seed);
  std::uniform_int_distribution<int> x(0, options_.width - 1), y(0, options_.height - 1), channel(0, 3);
  std::uniform_real_distribution<float> depth(options_.min_depth_m, options_.max_depth_m);
  std::uniform_real_distribution<float> log_radiance(-options_.log_radiance_range, options_.log_radiance_range);
  for (int f = 0; f < options_.num_ferns * options_.tests_per_fern; ++f) {
    Test test{x(rng), y(rng), channel(rng), 0.0f};
    test.threshold = test.channel == 0 ? depth(rng) : log_radiance(rng);
    tests_.push_back(test);
  }
  buckets_.assign(options_.num_ferns, std::vector<std::vector<int>>(1u << options_.tests_per_fern));
}

std::vector<std::uint8_t> FernDatabase::EncodeImage(const cv::Mat& image) const {
  HDRSLAM_CHECK(image.type() == CV_32FC4 && image.cols == options_.width && image.rows == options_.height,
                "place recognition: the image is not {}x{} CV_32FC4", options_.width, options_.height);
  std::vector<std::uint8_t> code(options_.num_ferns, 0);
  for (int f = 0; f < options_.num_ferns; ++f) {
    std::uint8_t bits = 0;
    for (int t = 0; t < options_.tests_per_fern; ++t) {
      const Test& test = tests_[f * options_.tests_per_fern + t];
      const float value = image.at<cv::Vec4f>(test.y, test.x)[test.channel];
      if (value > test.threshold) bits |= static_cast<std::uint8_t>(1u << t);  // NaN: 0
    }
    code[f] = bits;
  }
  return code;
}

std::vector<std::uint8_t> FernDatabase::Encode(const Frame& frame) const {
  return EncodeImage(PlaceImage(frame, options_.width, options_.height));
}

std::vector<PlaceCandidate> FernDatabase::Query(const std::vector<std::uint8_t>& code,
                                                const std::function<bool(int id)>& allowed,
                                                int max_results) const {
  HDRSLAM_CHECK(static_cast<int>(code.size()) == options_.num_ferns, "place recognition: a code of {} ferns, not {}",
                code.size(), options_.num_ferns);
  std::vector<int> votes(ids_.size(), 0);
  for (int f = 0; f < options_.num_ferns; ++f)
    for (const int entry : buckets_[f][code[f]]) ++votes[entry];
  std::vector<PlaceCandidate> candidates;
  for (std::size_t entry = 0; entry < ids_.size(); ++entry) {
    const double similarity = static_cast<double>(votes[entry]) / options_.num_ferns;
    if (similarity >= options_.min_similarity && (!allowed || allowed(ids_[entry])))
      candidates.push_back({ids_[entry], similarity});
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const PlaceCandidate& a, const PlaceCandidate& b) { return a.similarity > b.similarity; });
  const int limit = max_results > 0 ? max_results : options_.max_candidates;
  if (static_cast<int>(candidates.size()) > limit) candidates.resize(limit);
  return candidates;
}

void FernDatabase::Add(const std::vector<std::uint8_t>& code, int id) {
  HDRSLAM_CHECK(static_cast<int>(code.size()) == options_.num_ferns, "place recognition: a code of {} ferns, not {}",
                code.size(), options_.num_ferns);
  const int entry = static_cast<int>(ids_.size());
  ids_.push_back(id);
  for (int f = 0; f < options_.num_ferns; ++f) buckets_[f][code[f]].push_back(entry);
}

}  // namespace hdrslam
