// A PNG that lies about its size, for the tests of issue 19 (item 8): sizes are compared with the header before
// any pixel is decoded. Header-only, so that test_support.h (included by every test) stays as it is.
#pragma once

#include <cstdint>
#include <random>
#include <string>

namespace hdrslam::testing {

// The bytes of a well-formed PNG (signature, IHDR, IDAT, IEND, correct CRCs) whose header declares `width` x
// `height` 8-bit RGB but whose IDAT holds 1 KB of seeded garbage: decoding it fails (after allocating the
// declared size), so a reader that returns without an error has not tried to decode it.
inline std::string PngDeclaringSize(int width, int height) {
  const auto big_endian = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                       static_cast<char>(v)};
  };
  const auto crc32 = [](const std::string& bytes) {  // PNG's CRC-32 (ISO 3309), bitwise
    std::uint32_t crc = 0xffffffffu;
    for (const char byte : bytes) {
      crc ^= static_cast<unsigned char>(byte);
      for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return crc ^ 0xffffffffu;
  };
  const auto chunk = [&](const std::string& type, const std::string& data) {
    return big_endian(static_cast<std::uint32_t>(data.size())) + type + data + big_endian(crc32(type + data));
  };
  // IHDR: width, height, bit depth 8, colour type 2 (RGB), deflate, adaptive filtering, no interlace.
  const std::string header = big_endian(static_cast<std::uint32_t>(width)) +
                             big_endian(static_cast<std::uint32_t>(height)) + std::string("\x08\x02\0\0\0", 5);
  std::mt19937 rng(19);
  std::string garbage(1024, '\0');
  for (char& byte : garbage) byte = static_cast<char>(rng() & 0xff);
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", header) + chunk("IDAT", garbage) + chunk("IEND", "");
}

}  // namespace hdrslam::testing
