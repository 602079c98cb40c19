// Place recognition for loop closure (after ElasticFusion's randomised ferns, Glocker et al. 2015): a keyframe is
// reduced to a small image (80x60 by default) of depth and exposure-normalised log radiance, and encoded by
// randomised ferns: each fern makes a few binary tests (one channel at one pixel against a random threshold) and
// its code picks one of 2^tests buckets. Two frames are similar in the fraction of ferns whose codes agree. Log
// radiance is taken relative to the image's mean log luminance, so an exposure change (known, estimated or
// unknown: auto exposure without its log) does not change the code.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "hdrslam/slam/frame.h"

namespace hdrslam {

struct PlaceRecognitionOptions {
  int width = 80, height = 60;  // pixels of the encoded image
  int num_ferns = 500;
  int tests_per_fern = 4;       // bits per fern code (at most 8)
  float min_depth_m = 0.3f, max_depth_m = 4.0f;  // depth thresholds are drawn in this range
  float log_radiance_range = 2.0f;  // log2 thresholds are drawn in +-range around the image's mean (stops)
  double min_similarity = 0.35;  // fraction of agreeing ferns for a candidate
  int max_candidates = 1;       // best candidates a query returns
  unsigned seed = 23;           // the ferns' tests (fixed: codes are comparable within a run)
  bool Check() const;           // throws hdrslam::Error naming the field
};

struct PlaceCandidate {
  int id = 0;               // what Add was given
  double similarity = 0.0;  // fraction of ferns whose codes agree
};

// The small image ferns test: CV_32FC4 (depth m, log2 R, G, B relative to the mean log2 luminance); NaN where
// the frame has no depth (channel 0) or no valid colour (1-3).
cv::Mat PlaceImage(const Frame& frame, int width, int height);

class FernDatabase {
 public:
  explicit FernDatabase(const PlaceRecognitionOptions& options = {});  // throws for bad options
  std::vector<std::uint8_t> Encode(const Frame& frame) const;         // one code per fern
  std::vector<std::uint8_t> EncodeImage(const cv::Mat& place_image) const;
  // The most similar entries (at least min_similarity, best first, at most max_candidates, or `max_results`
  // when > 0) among those `allowed` accepts (all when empty).
  std::vector<PlaceCandidate> Query(const std::vector<std::uint8_t>& code,
                                    const std::function<bool(int id)>& allowed = {}, int max_results = 0) const;
  void Add(const std::vector<std::uint8_t>& code, int id);
  int size() const { return static_cast<int>(ids_.size()); }
  const PlaceRecognitionOptions& options() const { return options_; }

 private:
  struct Test {
    int x, y, channel;
    float threshold;
  };
  PlaceRecognitionOptions options_;
  std::vector<Test> tests_;                        // num_ferns x tests_per_fern
  std::vector<std::vector<std::vector<int>>> buckets_;  // fern -> code -> entries (indices into ids_)
  std::vector<int> ids_;
};

}  // namespace hdrslam
