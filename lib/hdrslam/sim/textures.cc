// Solid textures: hashed integer lattices give deterministic patterns without tables.
#include "hdrslam/sim/textures.h"

#include <cmath>
#include <cstdint>

namespace hdrslam {
namespace {

std::uint64_t Mix(std::uint64_t x) {  // splitmix64 finaliser
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// A cheap lattice hash (the render loop evaluates 24 per noise lookup): multiply-xorshift of the coordinates.
std::uint64_t Hash(std::uint64_t seed, std::int64_t a, std::int64_t b, std::int64_t c) {
  std::uint64_t h = seed ^ (static_cast<std::uint64_t>(a) * 0x9e3779b97f4a7c15ULL) ^
                    (static_cast<std::uint64_t>(b) * 0xc2b2ae3d27d4eb4fULL) ^
                    (static_cast<std::uint64_t>(c) * 0x165667b19e3779f9ULL);
  h ^= h >> 32;
  h *= 0xd6e8feb86659fd93ULL;
  h ^= h >> 29;
  return h;
}

double Unit(std::uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }


// Lattice values from a 32-bit multiply-xorshift: the noise is on every wall pixel of a frame.
float LatticeValue(std::uint32_t seed, std::uint32_t x, std::uint32_t y, std::uint32_t z) {
  std::uint32_t h = seed ^ (x * 0x9e3779b1u) ^ (y * 0x85ebca77u) ^ (z * 0xc2b2ae3du);
  h ^= h >> 15;
  h *= 0x2c1b3c6du;
  h ^= h >> 12;
  h *= 0x297a2d39u;
  h ^= h >> 15;
  return static_cast<float>(h >> 8) * (1.0f / 16777216.0f);
}

// Trilinear value noise in float (it runs on every wall pixel of a frame); p in lattice units.
float ValueNoise(double px, double py, double pz, std::uint32_t seed) {
  const double fx = std::floor(px), fy = std::floor(py), fz = std::floor(pz);
  const auto ix = static_cast<std::uint32_t>(static_cast<std::int64_t>(fx));
  const auto iy = static_cast<std::uint32_t>(static_cast<std::int64_t>(fy));
  const auto iz = static_cast<std::uint32_t>(static_cast<std::int64_t>(fz));
  const auto smooth = [](double t) { return static_cast<float>(t * t * (3.0 - 2.0 * t)); };
  const float tx = smooth(px - fx), ty = smooth(py - fy), tz = smooth(pz - fz);
  float corner[8];
  for (int k = 0; k < 8; ++k) corner[k] = LatticeValue(seed, ix + (k & 1), iy + ((k >> 1) & 1), iz + (k >> 2));
  const float x00 = corner[0] + tx * (corner[1] - corner[0]), x10 = corner[2] + tx * (corner[3] - corner[2]);
  const float x01 = corner[4] + tx * (corner[5] - corner[4]), x11 = corner[6] + tx * (corner[7] - corner[6]);
  const float y0 = x00 + ty * (x10 - x00), y1 = x01 + ty * (x11 - x01);
  return y0 + tz * (y1 - y0);
}

// Cell boundaries are shifted by an odd fraction so that faces at round coordinates (a box face at 0.5 m)
// do not lie on a boundary and flicker between two cells.
constexpr double kCellShift = 0.2137;

int Parity(double x) { return static_cast<int>(static_cast<std::int64_t>(std::floor(x)) & 1); }

// Rows of strokes: row pitch 1.8 x height, strokes one height long with gaps, some cells empty (word breaks).
bool OnMark(const Eigen::Vector3d& p, double height, std::uint64_t seed) {
  const double row_f = p.y() / (1.8 * height) + kCellShift;
  const double row = std::floor(row_f);
  const double in_row = row_f - row;  // [0, 1): the stroke band is the lower 1 / 1.8 of the pitch
  if (in_row > 1.0 / 1.8) return false;
  const double cell_f = p.x() / (0.7 * height) + kCellShift;
  const double cell = std::floor(cell_f);
  const std::uint64_t h = Hash(seed, static_cast<std::int64_t>(row), static_cast<std::int64_t>(cell), 7);
  if (Unit(h) < 0.22) return false;  // a space between words
  const double in_cell = cell_f - cell;
  const double width = 0.25 + 0.45 * Unit(Mix(h));  // stroke thickness relative to the cell
  const double band = in_row * 1.8;                 // [0, 1] across the stroke's height
  const double shape = Unit(Mix(h + 1));
  if (shape < 0.3) return in_cell < width;                        // a vertical stroke
  if (shape < 0.6) return band < 0.3 || in_cell < width * 0.6;    // an L
  return band > 0.35 && band < 0.65 ? in_cell < 0.9 : in_cell < width;  // a bar across
}

}  // namespace

double FractalValueNoise(const Eigen::Vector3d& p, std::uint64_t seed) {
  float sum = 0.0f, amplitude = 1.0f, norm = 0.0f;
  double frequency = 1.0;
  for (int octave = 0; octave < 3; ++octave) {
    const std::uint64_t mixed = Mix(seed + octave);
    sum += amplitude * ValueNoise(p.x() * frequency, p.y() * frequency, p.z() * frequency,
                                  static_cast<std::uint32_t>(mixed ^ (mixed >> 32)));
    norm += amplitude;
    amplitude *= 0.5f;
    frequency *= 2.0;
  }
  return sum / norm;
}

double TextureFactor(const Texture& texture, const Eigen::Vector3d& p) {
  const double s = texture.scale_m;
  switch (texture.kind) {
    case TextureKind::kNone: return 1.0;
    case TextureKind::kNoise: return 1.0 - texture.contrast * FractalValueNoise(p / s, texture.seed);
    case TextureKind::kChecker: {
      const int parity =
          Parity(p.x() / s + kCellShift) ^ Parity(p.y() / s + kCellShift) ^ Parity(p.z() / s + kCellShift);
      return parity ? 1.0 - texture.contrast : 1.0;
    }
    case TextureKind::kStripes: return Parity(p.x() / s + kCellShift) ? 1.0 - texture.contrast : 1.0;
    case TextureKind::kMarks: return OnMark(p, s, texture.seed) ? 1.0 - texture.contrast : 1.0;
  }
  return 1.0;
}

}  // namespace hdrslam
