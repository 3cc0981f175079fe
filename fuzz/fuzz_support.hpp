#pragma once
// Shared by the libFuzzer harnesses of fuzz/ (docs/reliability.md, "Fuzzing"): a scratch folder per
// process, files written from the fuzzer's bytes, and the one rule of what a reader may throw.
//
// The rule (core/error.hpp): bad bytes in a file are an InputError (FrameError for one frame) and
// a reader may refuse a value the caller passed with a PreconditionError; both are the reader's
// expected answers. Any other exception escaping a reader (std::bad_alloc from an allocation the
// file's header asked for, cv::Exception, std::out_of_range, a yaml-cpp or JSON exception) is a
// bug: it is printed with its type and the harness aborts, which libFuzzer reports as a crash
// with the input that caused it.

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <typeinfo>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"

namespace geomr::fuzz {

/// This process's scratch folder, /tmp/geomr-fuzz-PID, created on first use and removed at
/// exit. The path is never destroyed: its exit handler is registered before the static is fully
/// constructed, and exit() runs handlers and static destructors in reverse order of
/// registration, so a static path object would be freed before the handler reads it (an ASan
/// heap-use-after-free at the end of a fuzzing run).
inline const std::filesystem::path& scratchDir() {
  static const std::filesystem::path* const dir = [] {
    auto* d = new std::filesystem::path(std::filesystem::temp_directory_path() /
                                        ("geomr-fuzz-" + std::to_string(::getpid())));
    std::filesystem::create_directories(*d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(scratchDir(), ec);
    });
    return d;
  }();
  return *dir;
}

/// Writes `size` bytes to `path`, replacing the file (folders above it are created).
inline void writeBytes(const std::filesystem::path& path, const void* data, std::size_t size) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) {
    std::fprintf(stderr, "fuzz harness: cannot write '%s'\n", path.c_str());
    std::abort();
  }
}

inline void writeBytes(const std::filesystem::path& path, const std::string& bytes) {
  writeBytes(path, bytes.data(), bytes.size());
}

/// Writes the input to the scratch file `name` (the name the reader sees: loadMesh() and
/// readIntrinsicsFile() choose by extension) and returns its path.
inline std::string inputFile(const char* name, const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = scratchDir() / name;
  writeBytes(path, data, size);
  return path.string();
}

/// Writes `bytes` to `path` when present, removes `path` otherwise.
inline void writeOrRemove(const std::filesystem::path& path, const std::string* bytes) {
  if (bytes) {
    writeBytes(path, *bytes);
  } else {
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
}

/// The line that separates the files of one input in the folder harnesses (fuzz/corpus seeds and
/// scripts/fuzz.sh join their files with it).
inline const std::string kPartSeparator = "\n--8<--\n";

/// The input cut at kPartSeparator into at most `maxParts` files (the last keeps any further
/// separators): one part without a separator, up to `maxParts` with them.
inline std::vector<std::string> splitParts(const std::uint8_t* data, std::size_t size,
                                           std::size_t maxParts) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (parts.size() + 1 < maxParts) {
    const std::size_t at = all.find(kPartSeparator, start);
    if (at == std::string::npos) break;
    parts.push_back(all.substr(start, at - start));
    start = at + kPartSeparator.size();
  }
  parts.push_back(all.substr(start));
  return parts;
}

/// Runs `read`; InputError and PreconditionError are expected answers to bad bytes. Any other
/// exception is printed with its type and aborts the process (a crash for libFuzzer).
template <typename F>
void expectOnlyGeomrErrors(const char* harness, F&& read) {
  try {
    read();
  } catch (const InputError&) {
  } catch (const PreconditionError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: unexpected %s escaped the reader: %s\n", harness, typeid(e).name(),
                 e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "%s: an exception of unknown type escaped the reader\n", harness);
    std::abort();
  }
}

/// Writes a valid 8 x 6 frame: an 8-bit RGB PNG at `colorPath` and a 16-bit depth PNG (1000 mm)
/// at `depthPath`, the images the folder harnesses put beside the text files they fuzz.
inline void writeTinyFrame(const std::filesystem::path& colorPath,
                           const std::filesystem::path& depthPath) {
  std::filesystem::create_directories(colorPath.parent_path());
  std::filesystem::create_directories(depthPath.parent_path());
  if (!cv::imwrite(colorPath.string(), cv::Mat(6, 8, CV_8UC3, cv::Scalar(40, 90, 160))) ||
      !cv::imwrite(depthPath.string(), cv::Mat(6, 8, CV_16UC1, cv::Scalar(1000)))) {
    std::fprintf(stderr, "fuzz harness: cannot write a frame in '%s'\n",
                 colorPath.parent_path().c_str());
    std::abort();
  }
}

/// Opens the source `spec` and decodes up to `maxFrames` frames in order, as `geomr info
/// --frames` does: a bad frame (FrameError) is skipped, anything else ends the read.
inline void readSource(const std::string& spec, std::size_t maxFrames) {
  const auto source = openSource(spec);
  ReadOptions options;
  options.last = maxFrames;
  options.skipBadFrames = true;
  readFrames(*source, options, [](const RgbdFrame&) { return true; });
}

}  // namespace geomr::fuzz
