#pragma once
// Reading back the MP4 files GeoMR writes, from their own boxes (ISO/IEC 14496-12), so that the
// CLI tests need no video decoder.

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <optional>
#include <string>

namespace geomr::test {

inline std::string readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {(std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()};
}

inline std::uint32_t bigEndian32(const std::string& b, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(b[at + i]);
  return v;
}

/// Frames of a finalised MP4: its top-level boxes must tile the file and include `moov`, whose
/// `stsz` box (ISO/IEC 14496-12 8.7.3: size, type, version/flags, sample_size, sample_count)
/// gives the count. nullopt when the file is not a complete MP4.
inline std::optional<std::uint32_t> mp4FrameCount(const std::string& path) {
  const std::string b = readBytes(path);
  std::optional<std::size_t> moov;
  std::size_t at = 0, moovSize = 0;
  while (at + 8 <= b.size()) {
    const std::uint32_t size = bigEndian32(b, at);
    if (size < 8 || at + size > b.size()) return std::nullopt;  // 64-bit sizes are not written
    if (b.compare(at + 4, 4, "moov") == 0) {
      moov = at;
      moovSize = size;
    }
    at += size;
  }
  if (at != b.size() || !moov) return std::nullopt;
  const std::size_t stsz = b.find("stsz", *moov);
  if (stsz == std::string::npos || stsz + 16 > *moov + moovSize) return std::nullopt;
  return bigEndian32(b, stsz + 12);
}

/// Frames per second of a one-track MP4: the `mdhd` timescale (ticks per second; version 0:
/// size, type, version/flags, creation, modification, timescale) over the first `stts` entry's
/// sample duration (size, type, version/flags, entry_count, sample_count, sample_delta).
inline std::optional<double> mp4FrameRate(const std::string& path) {
  const std::string b = readBytes(path);
  const std::size_t mdhd = b.find("mdhd"), stts = b.find("stts");
  if (mdhd == std::string::npos || stts == std::string::npos || stts + 20 > b.size()) {
    return std::nullopt;
  }
  if (b[mdhd + 4] != 0) return std::nullopt;  // version 1 (64-bit times) is not written here
  const std::uint32_t timescale = bigEndian32(b, mdhd + 16);
  const std::uint32_t delta = bigEndian32(b, stts + 16);
  if (delta == 0) return std::nullopt;
  return static_cast<double>(timescale) / delta;
}

}  // namespace geomr::test
