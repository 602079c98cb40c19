// Calibration files: our CRF text and EXR vignetting formats (docs/formats.md examples, exact round trips,
// every rejected input) and the importers for radical .crf/.vgn and TUM monoVO pcalib.txt/vignette.png, whose
// files the tests build byte by byte from the documented layouts.
#include "hdrslam/radiometry/calibration_files.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/util/error.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ListFiles;
using testing::ErrorOf;
using testing::WarningsOf;
using testing::Loc;
using testing::TempDir;
using testing::WriteText;

// Verbatim from docs/formats.md, section "Inverse response (CRF) file".
constexpr const char* kDocCrf = R"(# example inverse response
# provenance: hand-written for docs/formats.md
valid_range 1 254
0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107 108 109 110 111 112 113 114 115 116 117 118 119 120 121 122 123 124 125 126 127 128 129 130 131 132 133 134 135 136 137 138 139 140 141 142 143 144 145 146 147 148 149 150 151 152 153 154 155 156 157 158 159 160 161 162 163 164 165 166 167 168 169 170 171 172 173 174 175 176 177 178 179 180 181 182 183 184 185 186 187 188 189 190 191 192 193 194 195 196 197 198 199 200 201 202 203 204 205 206 207 208 209 210 211 212 213 214 215 216 217 218 219 220 221 222 223 224 225 226 227 228 229 230 231 232 233 234 235 236 237 238 239 240 241 242 243 244 245 246 247 248 249 250 251 252 253 254 255
0 1 4 9 16 25 36 49 64 81 100 121 144 169 196 225 256 289 324 361 400 441 484 529 576 625 676 729 784 841 900 961 1024 1089 1156 1225 1296 1369 1444 1521 1600 1681 1764 1849 1936 2025 2116 2209 2304 2401 2500 2601 2704 2809 2916 3025 3136 3249 3364 3481 3600 3721 3844 3969 4096 4225 4356 4489 4624 4761 4900 5041 5184 5329 5476 5625 5776 5929 6084 6241 6400 6561 6724 6889 7056 7225 7396 7569 7744 7921 8100 8281 8464 8649 8836 9025 9216 9409 9604 9801 10000 10201 10404 10609 10816 11025 11236 11449 11664 11881 12100 12321 12544 12769 12996 13225 13456 13689 13924 14161 14400 14641 14884 15129 15376 15625 15876 16129 16384 16641 16900 17161 17424 17689 17956 18225 18496 18769 19044 19321 19600 19881 20164 20449 20736 21025 21316 21609 21904 22201 22500 22801 23104 23409 23716 24025 24336 24649 24964 25281 25600 25921 26244 26569 26896 27225 27556 27889 28224 28561 28900 29241 29584 29929 30276 30625 30976 31329 31684 32041 32400 32761 33124 33489 33856 34225 34596 34969 35344 35721 36100 36481 36864 37249 37636 38025 38416 38809 39204 39601 40000 40401 40804 41209 41616 42025 42436 42849 43264 43681 44100 44521 44944 45369 45796 46225 46656 47089 47524 47961 48400 48841 49284 49729 50176 50625 51076 51529 51984 52441 52900 53361 53824 54289 54756 55225 55696 56169 56644 57121 57600 58081 58564 59049 59536 60025 60516 61009 61504 62001 62500 63001 63504 64009 64516 65025
0 2 4 6 8 10 12 14 16 18 20 22 24 26 28 30 32 34 36 38 40 42 44 46 48 50 52 54 56 58 60 62 64 66 68 70 72 74 76 78 80 82 84 86 88 90 92 94 96 98 100 102 104 106 108 110 112 114 116 118 120 122 124 126 128 130 132 134 136 138 140 142 144 146 148 150 152 154 156 158 160 162 164 166 168 170 172 174 176 178 180 182 184 186 188 190 192 194 196 198 200 202 204 206 208 210 212 214 216 218 220 222 224 226 228 230 232 234 236 238 240 242 244 246 248 250 252 254 256 258 260 262 264 266 268 270 272 274 276 278 280 282 284 286 288 290 292 294 296 298 300 302 304 306 308 310 312 314 316 318 320 322 324 326 328 330 332 334 336 338 340 342 344 346 348 350 352 354 356 358 360 362 364 366 368 370 372 374 376 378 380 382 384 386 388 390 392 394 396 398 400 402 404 406 408 410 412 414 416 418 420 422 424 426 428 430 432 434 436 438 440 442 444 446 448 450 452 454 456 458 460 462 464 466 468 470 472 474 476 478 480 482 484 486 488 490 492 494 496 498 500 502 504 506 508 510
)";

std::string Row(const std::array<double, 256>& values) {
  std::string row;
  for (int i = 0; i < 256; ++i) row += fmt::format("{}{}", values[i], i < 255 ? " " : "\n");
  return row;
}

std::array<double, 256> Ramp(double scale) {
  std::array<double, 256> row{};
  for (int i = 0; i < 256; ++i) row[i] = scale * i;
  return row;
}

// A random non-decreasing table (fixed seed), positive at the top level.
InverseResponse::Table RandomTable(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> step(0.0, 1.0);
  InverseResponse::Table table{};
  for (auto& row : table) {
    double v = 0.0;
    for (double& x : row) x = (v += step(rng) * step(rng));
  }
  return table;
}

// --- radical's cv::Mat serialisation, written per docs/formats.md --------------------------------------
void PutU32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}
std::string RadicalMat(std::uint32_t type, std::uint32_t rows, std::uint32_t cols, const void* data,
                       std::size_t bytes) {
  std::string out;
  PutU32(out, 0xC4A1FDD9u);
  PutU32(out, type);
  PutU32(out, 2);
  PutU32(out, rows);
  PutU32(out, cols);
  out.append(static_cast<const char*>(data), bytes);
  return out;
}
void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// --- image files written byte by byte (independent of the library's writers) ----------------------------
void PutI32(std::string& out, std::int32_t v) { PutU32(out, static_cast<std::uint32_t>(v)); }
void PutF32(std::string& out, float v) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &v, 4);
  PutU32(out, bits);
}
void PutAttribute(std::string& out, const std::string& name, const std::string& type, const std::string& value) {
  out += name + '\0' + type + '\0';
  PutI32(out, static_cast<std::int32_t>(value.size()));
  out += value;
}

// A single-part, scan-line, uncompressed OpenEXR with FLOAT channels named `names` (one per channel of `image`,
// CV_32FC1/CV_32FC3); channels are stored in alphabetical order as the format requires.
std::string MinimalExr(const cv::Mat& image, const std::vector<std::string>& names) {
  std::vector<int> order(names.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return names[a] < names[b]; });
  std::string out;
  PutU32(out, 20000630u);  // magic 76 2f 31 01
  PutU32(out, 2u);         // version 2, single-part scan-line
  std::string channels;
  for (int c : order) {
    channels += names[c] + '\0';
    PutI32(channels, 2);               // FLOAT
    channels += std::string(4, '\0');  // pLinear + reserved
    PutI32(channels, 1);
    PutI32(channels, 1);
  }
  channels += '\0';
  PutAttribute(out, "channels", "chlist", channels);
  PutAttribute(out, "compression", "compression", std::string(1, '\0'));
  std::string box;
  for (int v : {0, 0, image.cols - 1, image.rows - 1}) PutI32(box, v);
  PutAttribute(out, "dataWindow", "box2i", box);
  PutAttribute(out, "displayWindow", "box2i", box);
  PutAttribute(out, "lineOrder", "lineOrder", std::string(1, '\0'));
  std::string one;
  PutF32(one, 1.0f);
  PutAttribute(out, "pixelAspectRatio", "float", one);
  std::string centre;
  PutF32(centre, 0.0f);
  PutF32(centre, 0.0f);
  PutAttribute(out, "screenWindowCenter", "v2f", centre);
  PutAttribute(out, "screenWindowWidth", "float", one);
  out += '\0';
  const std::size_t line_bytes = 8 + 4 * names.size() * static_cast<std::size_t>(image.cols);
  const std::size_t table_end = out.size() + 8 * static_cast<std::size_t>(image.rows);
  for (int y = 0; y < image.rows; ++y) {
    const std::uint64_t offset = table_end + line_bytes * static_cast<std::size_t>(y);
    PutU32(out, static_cast<std::uint32_t>(offset));
    PutU32(out, static_cast<std::uint32_t>(offset >> 32));
  }
  for (int y = 0; y < image.rows; ++y) {
    PutI32(out, y);
    PutI32(out, static_cast<std::int32_t>(line_bytes - 8));
    for (int c : order)
      for (int x = 0; x < image.cols; ++x) PutF32(out, image.ptr<float>(y)[x * image.channels() + c]);
  }
  return out;
}

// Binary PGM (P5; 16-bit samples big-endian) or PPM (P6), which OpenImageIO reads.
std::string Pnm(const cv::Mat& image) {
  const bool wide = image.depth() == CV_16U;
  std::string out =
      fmt::format("{}\n{} {}\n{}\n", image.channels() == 1 ? "P5" : "P6", image.cols, image.rows, wide ? 65535 : 255);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols * image.channels(); ++x) {
      if (wide) {
        const std::uint16_t v = image.ptr<std::uint16_t>(y)[x];
        out.push_back(static_cast<char>(v >> 8));
        out.push_back(static_cast<char>(v & 0xFF));
      } else {
        out.push_back(static_cast<char>(image.ptr<std::uint8_t>(y)[x]));
      }
    }
  return out;
}

TEST(InverseResponseFile, ParsesTheDocumentedExample) {
  TempDir dir;
  WriteText(dir / "example.crf.txt", kDocCrf);
  const InverseResponse response = ReadInverseResponse(dir / "example.crf.txt");
  EXPECT_EQ(response.valid_min(), 1);
  EXPECT_EQ(response.valid_max(), 254);
  for (int level : {0, 1, 17, 128, 254, 255}) {
    EXPECT_DOUBLE_EQ(response(0, level), level / 254.0) << level;
    EXPECT_DOUBLE_EQ(response(1, level), (level * level) / (254.0 * 254.0)) << level;
    EXPECT_DOUBLE_EQ(response(2, level), level / 254.0) << level;
  }
}

TEST(InverseResponseFile, RoundTripIsExactAndKeepsComments) {
  TempDir dir;
  const InverseResponse response = InverseResponse(RandomTable(7), 3, 250).Normalized();
  WriteInverseResponse(dir / "cam.crf.txt", response, {"calibrated by a test", "seed 7\nsecond line"});
  const std::string text = testing::ReadText(dir / "cam.crf.txt");
  EXPECT_EQ(text.rfind("# calibrated by a test\n# seed 7\n# second line\n", 0), 0u);
  EXPECT_THAT(text, HasSubstr("\nvalid_range 3 250\n"));

  const InverseResponse back = ReadInverseResponse(dir / "cam.crf.txt");
  EXPECT_EQ(back.valid_min(), 3);
  EXPECT_EQ(back.valid_max(), 250);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(back(c, 250), 1.0);
    for (int i = 0; i < 256; ++i) ASSERT_EQ(back(c, i), response(c, i)) << ChannelName(c) << " " << i;
  }

  // An unnormalised response is written normalised.
  const InverseResponse raw(RandomTable(8), 1, 254);
  WriteInverseResponse(dir / "raw.crf.txt", raw);
  const InverseResponse raw_back = ReadInverseResponse(dir / "raw.crf.txt");
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(raw_back(c, 254), 1.0);
    EXPECT_DOUBLE_EQ(raw_back(c, 100), raw(c, 100) / raw(c, 254));
  }
}

TEST(InverseResponseFile, MissingValidRangeDefaultsTo1And254) {
  TempDir dir;
  WriteText(dir / "r.txt", "# no range\n" + Row(Ramp(1)) + Row(Ramp(2)) + Row(Ramp(3)));
  const InverseResponse response = ReadInverseResponse(dir / "r.txt");
  EXPECT_EQ(response.valid_min(), 1);
  EXPECT_EQ(response.valid_max(), 254);
  EXPECT_DOUBLE_EQ(response(2, 127), 0.5);
}

TEST(InverseResponseFile, RejectsBadFilesNamingFileAndLine) {
  TempDir dir;
  const fs::path file = dir / "bad.crf.txt";
  const std::string head = "# provenance\nvalid_range 1 254\n";

  std::array<double, 256> short_row = Ramp(1);
  std::string row_255 = Row(short_row);
  row_255 = row_255.substr(0, row_255.rfind(' ')) + "\n";  // drop the last value
  WriteText(file, head + Row(Ramp(1)) + row_255 + Row(Ramp(1)));
  std::string message = ErrorOf([&] { ReadInverseResponse(file); });
  EXPECT_THAT(message, HasSubstr(Loc(file, 4)));
  EXPECT_THAT(message, HasSubstr("row G has 255 values, expected 256"));

  WriteText(file, head + Row(Ramp(1)) + Row(Ramp(1)));
  message = ErrorOf([&] { ReadInverseResponse(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("found 2 row(s)"));

  WriteText(file, head + Row(Ramp(1)) + Row(Ramp(1)) + Row(Ramp(1)) + Row(Ramp(1)));
  message = ErrorOf([&] { ReadInverseResponse(file); });
  EXPECT_THAT(message, HasSubstr(Loc(file, 6)));
  EXPECT_THAT(message, HasSubstr("found 4 row(s)"));

  std::array<double, 256> with_nan = Ramp(1);
  with_nan[40] = NAN;
  WriteText(file, head + Row(Ramp(1)) + Row(Ramp(1)) + Row(with_nan));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 5)));
  std::array<double, 256> with_inf = Ramp(1);
  with_inf[255] = INFINITY;
  WriteText(file, head + Row(with_inf) + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 3)));

  std::array<double, 256> decreasing = Ramp(1);
  decreasing[17] = 15.5;
  WriteText(file, head + Row(Ramp(1)) + Row(decreasing) + Row(Ramp(1)));
  message = ErrorOf([&] { ReadInverseResponse(file); });
  EXPECT_THAT(message, HasSubstr(Loc(file, 4)));
  EXPECT_THAT(message, HasSubstr("row G not non-decreasing at level 17"));

  std::array<double, 256> negative = Ramp(1);
  negative[0] = -1.0;
  WriteText(file, head + Row(negative) + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 3)));

  WriteText(file, "valid_range 200 100\n" + Row(Ramp(1)) + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 1)));
  WriteText(file, "valid_range 1\n" + Row(Ramp(1)) + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 1)));
  WriteText(file, "valid_range 1 254\n" + Row(Ramp(1)) + "valid_range 1 254\n" + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 3)));

  std::array<double, 256> zero_top{};
  WriteText(file, head + Row(zero_top) + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 3)));

  // Issue 19: a constant curve (every value 1) was accepted and made every surfel one colour.
  std::array<double, 256> constant;
  constant.fill(1.0);
  WriteText(file, head + Row(Ramp(1)) + Row(Ramp(1)) + Row(constant));
  message = ErrorOf([&] { ReadInverseResponse(file); });
  EXPECT_THAT(message, HasSubstr(Loc(file, 5)));
  EXPECT_THAT(message, HasSubstr("row B does not increase over the valid range [1, 254]"));
  std::array<double, 256> flat_inside = Ramp(1);  // rises only outside [LO, HI]
  for (int i = 10; i <= 200; ++i) flat_inside[i] = flat_inside[10];
  WriteText(file, "valid_range 10 200\n" + Row(flat_inside) + Row(Ramp(1)) + Row(Ramp(1)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(Loc(file, 2)));

  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(dir / "none.crf.txt"); }), HasSubstr("none.crf.txt"));
}

TEST(InverseResponseFile, WriterWritesNothingWhenTheTargetDirectoryIsMissing) {
  TempDir dir;
  const std::string message =
      ErrorOf([&] { WriteInverseResponse(dir / "sub" / "cam.crf.txt", InverseResponse::Srgb()); });
  EXPECT_THAT(message, HasSubstr("cam.crf.txt"));
  EXPECT_TRUE(ListFiles(dir.path()).empty());
}

TEST(RadicalCrf, ImportsBgrFloatMatrix) {
  TempDir dir;
  // Element I is (B, G, R): R = I, G = I^2, B = sqrt(I), in an arbitrary scale.
  std::vector<float> data;
  for (int i = 0; i < 256; ++i) {
    data.push_back(std::sqrt(static_cast<float>(i)));
    data.push_back(static_cast<float>(i * i));
    data.push_back(static_cast<float>(i) * 3.0f);
  }
  const std::string mat = RadicalMat(21 /* CV_32FC3 */, 1, 256, data.data(), data.size() * sizeof(float));
  EXPECT_EQ(static_cast<unsigned char>(mat[0]), 0xD9);  // the documented byte order of the magic
  EXPECT_EQ(static_cast<unsigned char>(mat[3]), 0xC4);
  WriteBytes(dir / "cam.crf", mat);
  const InverseResponse response = ReadInverseResponse(dir / "cam.crf");
  EXPECT_EQ(response.valid_min(), 1);
  EXPECT_EQ(response.valid_max(), 254);
  for (int level : {0, 9, 100, 254, 255}) {
    EXPECT_NEAR(response(0, level), level / 254.0, 1e-6) << level;
    EXPECT_NEAR(response(1, level), level * level / (254.0 * 254.0), 1e-6) << level;
    EXPECT_NEAR(response(2, level), std::sqrt(level / 254.0), 1e-6) << level;
  }

  // 256x1 is the same table.
  WriteBytes(dir / "col.crf", RadicalMat(21, 256, 1, data.data(), data.size() * sizeof(float)));
  EXPECT_NEAR(ReadInverseResponse(dir / "col.crf")(2, 64), std::sqrt(64 / 254.0), 1e-6);
}

TEST(RadicalCrf, RejectsWrongTypeSizeAndTruncation) {
  TempDir dir;
  const fs::path file = dir / "bad.crf";
  std::vector<float> data(256 * 3, 1.0f);
  WriteBytes(file, RadicalMat(5 /* CV_32FC1 */, 1, 256 * 3, data.data(), data.size() * sizeof(float)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr(file.string()));
  WriteBytes(file, RadicalMat(21, 1, 255, data.data(), 255 * 3 * sizeof(float)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr("256 elements"));
  WriteBytes(file, RadicalMat(21, 1, 256, data.data(), 100));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(file); }), HasSubstr("truncated"));
  std::vector<float> decreasing;
  for (int i = 0; i < 256; ++i)
    for (int c = 0; c < 3; ++c) decreasing.push_back(c == 1 && i == 17 ? 0.0f : static_cast<float>(i));
  WriteBytes(file, RadicalMat(21, 1, 256, decreasing.data(), decreasing.size() * sizeof(float)));
  const std::string message = ErrorOf([&] { ReadInverseResponse(file); });
  EXPECT_THAT(message, HasSubstr(file.string()));
  EXPECT_THAT(message, HasSubstr("row G is not non-decreasing at level 17"));
}

TEST(TumPcalib, AppliesOneRowToAllChannels) {
  TempDir dir;
  std::array<double, 256> g{};
  for (int i = 0; i < 256; ++i) g[i] = 2.0 + 253.0 * std::pow(i / 255.0, 1.8);  // offset 2 removed like DSO
  WriteText(dir / "pcalib.txt", Row(g));
  const InverseResponse response = ReadInverseResponse(dir / "pcalib.txt");
  EXPECT_EQ(response.valid_min(), 1);
  EXPECT_EQ(response.valid_max(), 254);
  for (int c = 0; c < 3; ++c) {
    EXPECT_DOUBLE_EQ(response(c, 0), 0.0);
    EXPECT_DOUBLE_EQ(response(c, 254), 1.0);
    EXPECT_DOUBLE_EQ(response(c, 100), (g[100] - 2.0) / (g[254] - 2.0));
  }

  std::array<double, 256> bad = g;
  bad[30] = 0.0;
  WriteText(dir / "pcalib.txt", "# monoVO\n" + Row(bad));
  const std::string message = ErrorOf([&] { ReadInverseResponse(dir / "pcalib.txt"); });
  EXPECT_THAT(message, HasSubstr(Loc(dir / "pcalib.txt", 2)));
  EXPECT_THAT(message, HasSubstr("level 30"));
}

// --- vignetting ------------------------------------------------------------------------------------------

cv::Mat RandomMap(int width, int height, unsigned seed) {
  cv::Mat map(height, width, CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(map, cv::RNG::UNIFORM, 0.05, 1.0);
  map.at<cv::Vec3f>(height / 2, width / 3) = cv::Vec3f(1.0f, 1.0f, 1.0f);
  return map;
}

TEST(VignettingFile, ExrRoundTripIsExactAndRgbOrdered) {
  TempDir dir;
  cv::Mat factors = RandomMap(37, 23, 3);
  factors.at<cv::Vec3f>(0, 0) = cv::Vec3f(0.25f, 0.5f, 0.75f);
  WriteVignetting(dir / "vig.exr", VignettingMap(factors));
  const VignettingMap back = ReadVignetting(dir / "vig.exr", cv::Size(37, 23));
  ASSERT_EQ(back.width(), 37);
  ASSERT_EQ(back.height(), 23);
  EXPECT_EQ(cv::norm(back.factors(), factors, cv::NORM_INF), 0.0);
  // Read independently through OpenImageIO: float channels in R, G, B order.
  const cv::Mat raw = ReadImage(dir / "vig.exr");
  ASSERT_EQ(raw.type(), CV_32FC3);
  EXPECT_EQ(raw.at<cv::Vec3f>(0, 0), cv::Vec3f(0.25f, 0.5f, 0.75f));
  EXPECT_EQ(ReadImageInfo(dir / "vig.exr").bits, 32);
  EXPECT_FALSE(ReadVignetting(dir / "vig.exr").empty());  // size check is optional
}

TEST(VignettingFile, RejectsBadExrFiles) {
  TempDir dir;
  WriteVignetting(dir / "vig.exr", VignettingMap(RandomMap(16, 12, 4)));
  std::string message = ErrorOf([&] { ReadVignetting(dir / "vig.exr", cv::Size(640, 480)); });
  EXPECT_THAT(message, HasSubstr((dir / "vig.exr").string()));
  EXPECT_THAT(message, HasSubstr("16x12"));

  cv::Mat out_of_range = RandomMap(16, 12, 5);
  out_of_range.at<cv::Vec3f>(4, 7)[1] = 1.5f;
  WriteBytes(dir / "over.exr", MinimalExr(out_of_range, {"R", "G", "B"}));
  message = ErrorOf([&] { ReadVignetting(dir / "over.exr"); });
  EXPECT_THAT(message, HasSubstr((dir / "over.exr").string()));
  EXPECT_THAT(message, HasSubstr("(7, 4)"));

  cv::Mat zero = RandomMap(16, 12, 5);
  zero.at<cv::Vec3f>(2, 3)[0] = 0.0f;
  WriteBytes(dir / "zero.exr", MinimalExr(zero, {"R", "G", "B"}));
  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "zero.exr"); }), HasSubstr("(3, 2)"));

  cv::Mat dim = RandomMap(16, 12, 6) * 0.5;
  WriteBytes(dir / "dim.exr", MinimalExr(dim, {"R", "G", "B"}));
  message = ErrorOf([&] { ReadVignetting(dir / "dim.exr"); });
  EXPECT_THAT(message, HasSubstr((dir / "dim.exr").string()));
  EXPECT_THAT(message, HasSubstr("maximum"));

  WriteBytes(dir / "grey.exr", MinimalExr(cv::Mat(12, 16, CV_32FC1, cv::Scalar(1.0f)), {"Y"}));
  message = ErrorOf([&] { ReadVignetting(dir / "grey.exr"); });
  EXPECT_THAT(message, HasSubstr((dir / "grey.exr").string()));
  EXPECT_THAT(message, HasSubstr("no channel R"));

  // A valid foreign (uncompressed) EXR reads, channels matched by name.
  cv::Mat foreign = RandomMap(16, 12, 8);
  WriteBytes(dir / "foreign.exr", MinimalExr(foreign, {"R", "G", "B"}));
  EXPECT_EQ(cv::norm(ReadVignetting(dir / "foreign.exr", cv::Size(16, 12)).factors(), foreign, cv::NORM_INF), 0.0);

  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "none.exr"); }), HasSubstr("none.exr"));
}

// Issue 21, item 6: maps from other tools rarely peak at exactly 1. Channel maxima within [0.99, 1.01] are
// renormalised (each channel divided by its maximum) with one warning naming the file; 0.95 is still refused.
TEST(VignettingFile, RenormalisesExrMapsWhoseMaximaAreNearlyOne) {
  TempDir dir;
  const cv::Mat exact = RandomMap(16, 12, 9);
  for (const auto& [name, scale] : {std::pair{"low.exr", cv::Vec3f(0.9998f, 1.0f, 0.995f)},
                                    std::pair{"high.exr", cv::Vec3f(1.0f, 1.009f, 1.0002f)}}) {
    SCOPED_TRACE(name);
    cv::Mat scaled;
    cv::multiply(exact, cv::Scalar(scale[0], scale[1], scale[2]), scaled);
    WriteBytes(dir / name, MinimalExr(scaled, {"R", "G", "B"}));
    VignettingMap map;
    const std::string warnings = WarningsOf([&] { map = ReadVignetting(dir / name, cv::Size(16, 12)); });
    EXPECT_THAT(warnings, HasSubstr((dir / name).string()));
    EXPECT_THAT(warnings, HasSubstr("renormalised"));
    EXPECT_EQ(std::count(warnings.begin(), warnings.end(), '\n'), 1) << warnings;  // one warning, not per channel
    // Each channel divided by its maximum: the original map back, within float rounding.
    EXPECT_LT(cv::norm(map.factors(), exact, cv::NORM_INF), 1e-6);
    std::vector<cv::Mat> planes;
    cv::split(map.factors(), planes);
    for (const cv::Mat& plane : planes) {
      double max_value = 0.0;
      cv::minMaxLoc(plane, nullptr, &max_value);
      EXPECT_EQ(max_value, 1.0);
    }
  }
  // A map that is already normalised reads without a warning.
  WriteBytes(dir / "exact.exr", MinimalExr(exact, {"R", "G", "B"}));
  EXPECT_EQ(WarningsOf([&] { ReadVignetting(dir / "exact.exr"); }), "");
  // Outside the window the error stays: 0.95 (a dim map) and 1.05 (over 1) name the file.
  cv::Mat dim;
  cv::multiply(exact, cv::Scalar(1.0, 0.95, 1.0), dim);
  WriteBytes(dir / "dim.exr", MinimalExr(dim, {"R", "G", "B"}));
  std::string message = ErrorOf([&] { ReadVignetting(dir / "dim.exr"); });
  EXPECT_THAT(message, HasSubstr((dir / "dim.exr").string()));
  EXPECT_THAT(message, HasSubstr("channel G has maximum 0.9"));
  cv::Mat over;
  cv::multiply(exact, cv::Scalar(1.05, 1.0, 1.0), over);
  WriteBytes(dir / "over.exr", MinimalExr(over, {"R", "G", "B"}));
  message = ErrorOf([&] { ReadVignetting(dir / "over.exr"); });
  EXPECT_THAT(message, HasSubstr((dir / "over.exr").string()));
  EXPECT_THAT(message, HasSubstr("outside (0, 1]"));
}

TEST(VignettingFile, WriterRefusesBadMapsAndWritesNothing) {
  TempDir dir;
  EXPECT_THAT(ErrorOf([&] { WriteVignetting(dir / "v.exr", VignettingMap()); }), HasSubstr("v.exr"));
  cv::Mat dim = RandomMap(8, 8, 9) * 0.5;
  const std::string message = ErrorOf([&] { WriteVignetting(dir / "v.exr", VignettingMap(dim)); });
  EXPECT_THAT(message, HasSubstr("v.exr"));
  EXPECT_THAT(message, HasSubstr("maximum"));
  EXPECT_TRUE(ListFiles(dir.path()).empty());
}

std::string VgnNonparametric(const cv::Mat& bgr) {
  return "NonparametricVignettingModel\n" + RadicalMat(21, static_cast<std::uint32_t>(bgr.rows),
                                                       static_cast<std::uint32_t>(bgr.cols), bgr.data,
                                                       bgr.total() * bgr.elemSize());
}

TEST(RadicalVgn, ImportsNonparametricModelReorderingChannels) {
  TempDir dir;
  // BGR map in radical's scale: B = 0.4 everywhere, G = a ramp in x, R = 2 * ramp in y.
  const int w = 20, h = 10;
  cv::Mat bgr(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) bgr.at<cv::Vec3f>(y, x) = cv::Vec3f(0.4f, 0.1f + 0.04f * x, 2.0f * (1 + y));
  WriteBytes(dir / "cam.vgn", VgnNonparametric(bgr));
  const VignettingMap map = ReadVignetting(dir / "cam.vgn");
  ASSERT_EQ(map.width(), w);
  ASSERT_EQ(map.height(), h);
  EXPECT_FLOAT_EQ(map.at(5, 4, 0), 5.0f / 10.0f);                              // R = y ramp / max
  EXPECT_FLOAT_EQ(map.at(5, 4, 1), (0.1f + 0.04f * 5) / (0.1f + 0.04f * 19));  // G = x ramp / max
  EXPECT_FLOAT_EQ(map.at(5, 4, 2), 1.0f);                                      // B constant

  // A smaller map is resampled to the colour image size (bilinear keeps a linear ramp in the interior).
  const VignettingMap up = ReadVignetting(dir / "cam.vgn", cv::Size(2 * w, 2 * h));
  ASSERT_EQ(up.width(), 2 * w);
  ASSERT_EQ(up.height(), 2 * h);
  EXPECT_NEAR(up.at(21, 9, 0), (1 + (9 + 0.5) / 2 - 0.5) / 10.0, 1e-5);
  EXPECT_NEAR(up.at(21, 9, 2), 1.0, 1e-6);
  EXPECT_TRUE(VignettingMap::Validate(up.factors()).empty());
}

TEST(RadicalVgn, ImportsPolynomialModel) {
  TempDir dir;
  const int w = 64, h = 48;
  // Coefficients [cx, cy, b1, b2, b3], channel order B, G, R.
  const double k[5][3] = {{30, 31, 32}, {20, 21, 22}, {-1e-4, -2e-4, -3e-4}, {1e-9, 0, 0}, {0, 0, -1e-13}};
  std::vector<double> data;
  for (const auto& coefficient : k) data.insert(data.end(), coefficient, coefficient + 3);
  WriteBytes(dir / "poly.vgn", "PolynomialVignettingModel 3 64 48\n" +
                                   RadicalMat(22 /* CV_64FC3 */, 1, 5, data.data(), data.size() * sizeof(double)));
  auto model = [&](int b, double x, double y) {
    const double r2 = (k[0][b] - x) * (k[0][b] - x) + (k[1][b] - y) * (k[1][b] - y);
    return 1.0 + k[2][b] * r2 + k[3][b] * r2 * r2 + k[4][b] * r2 * r2 * r2;
  };
  const VignettingMap map = ReadVignetting(dir / "poly.vgn");
  ASSERT_EQ(map.width(), w);
  ASSERT_EQ(map.height(), h);
  // Each channel peaks at 1 at its integer centre, so normalisation leaves the model values unchanged.
  EXPECT_FLOAT_EQ(map.at(32, 22, 0), 1.0f);  // R centre (32, 22)
  EXPECT_FLOAT_EQ(map.at(30, 20, 2), 1.0f);  // B centre (30, 20)
  EXPECT_NEAR(map.at(3, 40, 0), model(2, 3, 40), 1e-6);
  EXPECT_NEAR(map.at(3, 40, 1), model(1, 3, 40), 1e-6);
  EXPECT_NEAR(map.at(60, 5, 2), model(0, 60, 5), 1e-6);

  // At half size, pixel x samples the model at 2x + 0.5.
  const VignettingMap half = ReadVignetting(dir / "poly.vgn", cv::Size(32, 24));
  ASSERT_EQ(half.width(), 32);
  double max_r = 0.0;
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 32; ++x) max_r = std::max(max_r, model(2, 2 * x + 0.5, 2 * y + 0.5));
  EXPECT_NEAR(half.at(5, 7, 0), model(2, 10.5, 14.5) / max_r, 1e-6);

  WriteBytes(dir / "deg2.vgn",
             "PolynomialVignettingModel 2 64 48\n" + RadicalMat(22, 1, 4, data.data(), 4 * 3 * sizeof(double)));
  std::string message = ErrorOf([&] { ReadVignetting(dir / "deg2.vgn"); });
  EXPECT_THAT(message, HasSubstr((dir / "deg2.vgn").string()));
  EXPECT_THAT(message, HasSubstr("PolynomialVignettingModel 3 W H"));
}

TEST(RadicalVgn, RejectsBadFiles) {
  TempDir dir;
  cv::Mat bgr(4, 4, CV_32FC3, cv::Scalar(1, 1, 1));
  bgr.at<cv::Vec3f>(1, 1)[0] = NAN;
  WriteBytes(dir / "nan.vgn", VgnNonparametric(bgr));
  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "nan.vgn"); }), HasSubstr((dir / "nan.vgn").string()));

  std::string truncated = VgnNonparametric(cv::Mat(4, 4, CV_32FC3, cv::Scalar(1, 1, 1)));
  truncated.resize(truncated.size() - 10);
  WriteBytes(dir / "short.vgn", truncated);
  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "short.vgn"); }), HasSubstr("truncated"));

  std::string wrong_magic = VgnNonparametric(cv::Mat(4, 4, CV_32FC3, cv::Scalar(1, 1, 1)));
  wrong_magic[std::string("NonparametricVignettingModel\n").size()] = 0;
  WriteBytes(dir / "magic.vgn", wrong_magic);
  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "magic.vgn"); }), HasSubstr("magic"));
}

// Sizes in headers are checked before anything is allocated (tests/fuzz/regression/crf/): a header may claim any
// size, the reader must not try to allocate it.
TEST(RadicalFiles, ImplausibleHeaderSizesAreErrorsBeforeAllocating) {
  TempDir dir;
  const std::vector<float> some(64, 0.5f);
  WriteBytes(dir / "huge.crf", RadicalMat(21, 65536, 65536, some.data(), some.size() * sizeof(float)));
  EXPECT_THAT(ErrorOf([&] { ReadInverseResponse(dir / "huge.crf"); }),
              HasSubstr("truncated radical cv::Mat: 256 data bytes for 65536x65536"));
  std::vector<double> data(5 * 3, 0.0);
  WriteBytes(dir / "huge.vgn", "PolynomialVignettingModel 3 2000000000 2000000000\n" +
                                   RadicalMat(22, 1, 5, data.data(), data.size() * sizeof(double)));
  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "huge.vgn"); }),
              HasSubstr("polynomial .vgn header declares an implausible size 2000000000x2000000000"));
}

TEST(TumVignette, Imports16And8BitGreyImages) {
  TempDir dir;
  const int w = 24, h = 16;
  cv::Mat grey16(h, w, CV_16UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) grey16.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(1000 + 100 * x);
  grey16.at<std::uint16_t>(0, 0) = 0;             // outside the image circle
  WriteBytes(dir / "vignette.pgm", Pnm(grey16));  // PNG in TUM; any grey format OpenImageIO reads
  const VignettingMap map = ReadVignetting(dir / "vignette.pgm", cv::Size(w, h));
  const float max_value = 1000 + 100 * (w - 1);
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(map.at(5, 3, c), (1000 + 500) / max_value);
    EXPECT_FLOAT_EQ(map.at(w - 1, 7, c), 1.0f);
    EXPECT_FLOAT_EQ(map.at(0, 0, c), VignettingMap::kMinFactor);
  }

  cv::Mat grey8(h, w, CV_8UC1);
  for (int x = 0; x < w; ++x) grey8.col(x).setTo(10 * (x + 1));
  WriteBytes(dir / "vignette8.pgm", Pnm(grey8));
  const VignettingMap map8 = ReadVignetting(dir / "vignette8.pgm");
  EXPECT_FLOAT_EQ(map8.at(11, 2, 1), 120.0f / 240.0f);

  WriteBytes(dir / "colour.ppm", Pnm(cv::Mat(h, w, CV_8UC3, cv::Scalar(9, 9, 9))));
  std::string message = ErrorOf([&] { ReadVignetting(dir / "colour.ppm"); });
  EXPECT_THAT(message, HasSubstr((dir / "colour.ppm").string()));
  EXPECT_THAT(message, HasSubstr("one (grey) channel"));
  WriteBytes(dir / "black.pgm", Pnm(cv::Mat(h, w, CV_8UC1, cv::Scalar(0))));
  EXPECT_THAT(ErrorOf([&] { ReadVignetting(dir / "black.pgm"); }), HasSubstr((dir / "black.pgm").string()));
}

}  // namespace
}  // namespace hdrslam
