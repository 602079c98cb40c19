// Internal to the image readers in io/ (image_io.cc, klg.cc): OpenImageIO's error of a failed read, as one line.
// Not installed (lib/CMakeLists.txt): it includes OpenImageIO, a private dependency.
#pragma once

#include <string>

#include <OpenImageIO/imageio.h>

namespace hdrslam::internal {

// The first line of the reader's error, taking every pending one (and the global one), so that OpenImageIO does
// not print them again when the reader is destroyed.
inline std::string TakeOiioError(OIIO::ImageInput& input) {
  std::string why = input.geterror();
  while (input.has_error()) input.geterror();
  OIIO::geterror();
  why = why.substr(0, why.find('\n'));
  return why.empty() ? "no reason given" : why;
}

}  // namespace hdrslam::internal
