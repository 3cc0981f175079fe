// Corrupt `.oni` containers are input errors naming the file and the byte, never a crash inside
// libOniFile (issue 20 A.4). Each case corrupts a copy of the bundled Kinect recording; the byte
// offsets come from the ONI layout of OpenNI2's DataRecords.h, walked here independently of
// GeoMR's validator: a 24-byte file header ("NI10", version 1.0.1.0, largest timestamp, largest
// node id), then records of a 28-byte header (magic "NIR\0", type, node id, fields size, payload
// size, undo position) followed by their fields and payload. A property record's fields are a
// name (32-bit length counting the NUL, then the characters), a 32-bit data size and the data; a
// node-added record's are a name, node type, codec, frame count, two timestamps and the position
// of its seek table; a frame record's a timestamp and a frame number.

#include <cstdint>
#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace {

using ::testing::HasSubstr;

const std::string kRecording = "rgbd/oni/kinect-v1-12frames.oni";

constexpr std::uint32_t kIntProperty = 3;
constexpr std::uint32_t kStringProperty = 5;
constexpr std::uint32_t kGeneralProperty = 6;
constexpr std::uint32_t kStateReady = 9;
constexpr std::uint32_t kFrame = 10;
constexpr std::uint32_t kEnd = 11;
constexpr std::uint32_t kNodeAdded = 13;
constexpr std::uint32_t kSeekTable = 14;
constexpr std::uint32_t kDepthNode = 2;  // node ids of the bundled recording
constexpr std::uint32_t kImageNode = 3;

std::uint32_t getU32(const std::string& bytes, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes.at(at + i));
  return v;
}

std::uint64_t getU64(const std::string& bytes, std::size_t at) {
  return getU32(bytes, at) | std::uint64_t{getU32(bytes, at + 4)} << 32;
}

void putU32(std::string& bytes, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes.at(at + i) = static_cast<char>((v >> (8 * i)) & 0xFF);
}

std::string u32Bytes(std::uint32_t v) {
  std::string bytes(4, '\0');
  putU32(bytes, 0, v);
  return bytes;
}

struct OniRecord {
  std::size_t offset = 0;
  std::uint32_t type = 0;
  std::uint32_t node = 0;
  std::uint32_t fields = 0;
  std::uint32_t payload = 0;
  std::string name;  ///< property or node name, empty for other records
};

std::vector<OniRecord> walkRecords(const std::string& bytes) {
  std::vector<OniRecord> records;
  std::size_t at = 24;
  while (at + 28 <= bytes.size()) {
    OniRecord r;
    r.offset = at;
    r.type = getU32(bytes, at + 4);
    r.node = getU32(bytes, at + 8);
    r.fields = getU32(bytes, at + 12);
    r.payload = getU32(bytes, at + 16);
    if ((r.type >= kIntProperty && r.type <= kGeneralProperty) || r.type == kNodeAdded) {
      r.name = bytes.substr(at + 32, getU32(bytes, at + 28) - 1);
    }
    records.push_back(r);
    if (r.type == kEnd) break;
    at += std::size_t{r.fields} + r.payload;
  }
  return records;
}

/// The bundled recording, with its records, for one corruption.
struct Recording {
  std::string bytes;
  std::vector<OniRecord> records;

  Recording() {
    std::ifstream in(geomr::test::dataPath(kRecording), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    records = walkRecords(bytes);
  }
  /// The first record of `type` (of `node`, named `name`, when given).
  const OniRecord& find(std::uint32_t type, std::uint32_t node, const std::string& name = "") {
    for (const OniRecord& r : records) {
      if (r.type == type && r.node == node && (name.empty() || r.name == name)) return r;
    }
    throw std::runtime_error("test: no such record in the ONI file");
  }
  /// Offset of the data of property `name` of `node` (after its name and data size).
  std::size_t propertyData(std::uint32_t type, std::uint32_t node, const std::string& name) {
    return find(type, node, name).offset + 28 + 4 + name.size() + 1 + 4;
  }
  std::string write(const geomr::test::TempDir& tmp, const std::string& name) const {
    const std::string path = tmp / (name + ".oni");
    std::ofstream(path, std::ios::binary) << bytes;
    return path;
  }
};

/// `recording` in the format before 1.0.1.0 (here 1.0.0.7), which libOniFile plays as well:
/// record headers of 24 bytes (a 32-bit undo position), a 32-bit seek table position in
/// node-added records, and seek table entries of 16 bytes (a 32-bit frame position).
std::string toFormat1007(const Recording& recording) {
  std::map<std::uint64_t, std::uint32_t> moved{{0, 0}};  // record offsets, old to new
  std::uint32_t at = 24;
  for (const OniRecord& r : recording.records) {
    moved[r.offset] = at;
    const std::uint32_t payload = r.type == kSeekTable ? r.payload / 20 * 16 : r.payload;
    at += r.fields - 4 - (r.type == kNodeAdded ? 4 : 0) + payload;
  }
  std::string out = recording.bytes.substr(0, 24);
  out[4] = 1;  // major, minor, maintenance (16 bits), build (32 bits)
  out[5] = out[6] = out[7] = 0;
  putU32(out, 8, 7);
  for (const OniRecord& r : recording.records) {
    std::string fields = recording.bytes.substr(r.offset + 28, r.fields - 28);
    std::string payload = recording.bytes.substr(r.offset + r.fields, r.payload);
    if (r.type == kNodeAdded) {
      const std::uint64_t seekTable = getU64(fields, fields.size() - 8);
      fields.replace(fields.size() - 8, 8, u32Bytes(moved.at(seekTable)));
    }
    if (r.type == kSeekTable) {
      std::string entries;
      for (std::size_t e = 0; e < payload.size(); e += 20) {
        entries += payload.substr(e, 12) + u32Bytes(moved.at(getU64(payload, e + 12)));
      }
      payload = entries;
    }
    const std::uint64_t undo = getU64(recording.bytes, r.offset + 20);
    out += recording.bytes.substr(r.offset, 12) +
           u32Bytes(static_cast<std::uint32_t>(24 + fields.size())) +
           u32Bytes(static_cast<std::uint32_t>(payload.size())) + u32Bytes(moved.at(undo)) +
           fields + payload;
  }
  return out;
}

bool sameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

/// Opens `path` and reads every frame; returns the InputError's message (a test failure for any
/// other outcome).
std::string inputErrorOf(const std::string& path) {
  try {
    auto source = geomr::openSource(path);
    while (source->next()) {
    }
  } catch (const geomr::FrameError& e) {
    ADD_FAILURE() << "a frame error, expected the recording to be refused: " << e.what();
    return {};
  } catch (const geomr::InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an input error: " << e.what();
    return {};
  }
  ADD_FAILURE() << "no error for a corrupt recording";
  return {};
}

/// Expects `recording` to be refused with a message naming the file, `byte` and `what`.
void expectRefused(const Recording& recording, const std::string& name, std::size_t byte,
                   const std::string& what) {
  SCOPED_TRACE(name);
  geomr::test::TempDir tmp;
  const std::string path = recording.write(tmp, name);
  const std::string message = inputErrorOf(path);
  EXPECT_THAT(message, HasSubstr(path));
  // "byte N: ..." or "byte N (... record at byte M): ...".
  const std::string at = "': byte " + std::to_string(byte);
  EXPECT_TRUE(message.find(at + ":") != std::string::npos ||
              message.find(at + " (") != std::string::npos)
      << message;
  EXPECT_THAT(message, HasSubstr(what));
}

TEST(OniValidation, BundledRecordingPasses) {
  // 12 depth and 12 colour frames, 640 x 480 (data/README.md).
  auto source = geomr::openSource(geomr::test::dataPath(kRecording));
  ASSERT_EQ(source->info().frameCount, 12u);
  std::size_t frames = 0;
  while (auto frame = source->next()) {
    EXPECT_EQ(frame->depth.cols, 640);
    EXPECT_EQ(frame->depth.rows, 480);
    ++frames;
  }
  EXPECT_EQ(frames, 12u);
}

TEST(OniValidation, PropertyDataIsNotJudged) {
  // Only what libOniFile interprets is checked: a changed byte inside the depth node's D2S table
  // (20002 bytes handed on to the application) still plays.
  Recording recording;
  recording.bytes.at(recording.propertyData(kGeneralProperty, kDepthNode, "D2S") + 1000) ^= 0x5A;
  geomr::test::TempDir tmp;
  auto source = geomr::openSource(recording.write(tmp, "d2s"));
  std::size_t frames = 0;
  while (source->next()) ++frames;
  EXPECT_EQ(frames, 12u);
}

TEST(OniValidation, FormatWith32BitOffsetsPasses) {
  // Frame for frame the bundled recording, rewritten in format 1.0.0.7.
  Recording recording;
  Recording legacy;
  legacy.bytes = toFormat1007(recording);
  geomr::test::TempDir tmp;
  auto original = geomr::openSource(geomr::test::dataPath(kRecording));
  auto source = geomr::openSource(legacy.write(tmp, "format1007"));
  std::size_t frames = 0;
  while (auto frame = source->next()) {
    auto expected = original->next();
    ASSERT_TRUE(expected.has_value());
    EXPECT_TRUE(sameImage(frame->depth, expected->depth));
    EXPECT_TRUE(sameImage(frame->color, expected->color));
    ++frames;
  }
  EXPECT_EQ(frames, 12u);
}

// The inputs below crashed GeoMR inside Device::open() before the container was validated.

TEST(OniValidation, NonAsciiPropertyNameThatCrashedLibOniFile) {
  // Seed 8 of 200 files with 20 random bytes in the first 30 KB (Python random.Random(seed),
  // 20 x (offset randrange(30720), value randrange(256))): SIGSEGV in libOniFile. Minimised to
  // one byte, 'IsFrameBased' -> 'IsFrameBas\xCEd' in an integer property of the image node:
  // xnOSStrCRC32 indexes its table with the sign-extended byte.
  Recording recording;
  const OniRecord& property = recording.find(kIntProperty, kImageNode, "IsFrameBased");
  constexpr std::size_t kByte = 29404;
  ASSERT_EQ(property.offset + 28 + 4 + 10, kByte);  // the second 'e' of the name
  ASSERT_EQ(recording.bytes[kByte], 'e');
  recording.bytes[kByte] = '\xCE';
  expectRefused(recording, "seed8", kByte, "0xCE");
}

TEST(OniValidation, GeneratorWithoutCodecThatCrashedLibOniFile) {
  // Codec 0 on the depth node: libOniFile creates no codec and decodes its first frame with a
  // null one (SIGSEGV).
  Recording recording;
  const std::size_t codecAt = recording.find(kNodeAdded, kDepthNode).offset + 28 + 4 + 7 + 4;
  ASSERT_EQ(recording.bytes.substr(codecAt, 4), "16zT");
  putU32(recording.bytes, codecAt, 0);
  expectRefused(recording, "codec", codecAt, "codec");
}

TEST(OniValidation, FrameBeforeStateReadyThatCrashedLibOniFile) {
  // The image node's state-ready record given to the (already ready) depth node: the image
  // node's first frame comes before its codec exists (SIGSEGV).
  Recording recording;
  putU32(recording.bytes, recording.find(kStateReady, kImageNode).offset + 8, kDepthNode);
  const std::size_t frameAt = recording.find(kFrame, kImageNode).offset;
  expectRefused(recording, "ready", frameAt + 8, "before its state-ready record");
}

TEST(OniValidation, HugeCountsThatThrewBadAlloc) {
  // std::bad_alloc out of Device::open() ("internal error"): a node table of 2^31 entries, and a
  // property copied with a size of 4 GB.
  {
    Recording recording;
    putU32(recording.bytes, 20, 0x7FFFFFFF);
    expectRefused(recording, "nodes", 20, "largest node id");
  }
  {
    Recording recording;
    const std::size_t dataAt = recording.propertyData(kGeneralProperty, kDepthNode, "D2S");
    putU32(recording.bytes, dataAt - 4, 0xFFFFF000);
    expectRefused(recording, "size", dataAt, "property data");
  }
}

TEST(OniValidation, BadSignatureOrVersion) {
  {
    Recording recording;
    recording.bytes[3] = '1';
    expectRefused(recording, "magic", 0, "'NI10'");
  }
  {
    Recording recording;
    recording.bytes[5] = 2;  // version 1.2.1.0
    expectRefused(recording, "version", 4, "version 1.2.1.0");
  }
}

TEST(OniValidation, RecordSizesPastTheEndOfTheFile) {
  {
    Recording recording;
    const std::size_t at = recording.find(kGeneralProperty, kDepthNode, "D2S").offset;
    putU32(recording.bytes, at + 12, static_cast<std::uint32_t>(recording.bytes.size()));
    expectRefused(recording, "fields", at + 12, "fields size");
  }
  {
    Recording recording;
    const std::size_t at = recording.find(kFrame, kDepthNode).offset;
    putU32(recording.bytes, at + 16, static_cast<std::uint32_t>(recording.bytes.size()));
    expectRefused(recording, "payload", at + 16, "payload");
  }
  {
    // Cut at the depth node's seek table: the records stop short of an end record.
    Recording recording;
    const std::size_t at = recording.find(kSeekTable, kDepthNode).offset;
    recording.bytes.resize(at);
    expectRefused(recording, "no-end", at, "without an end record");
    recording.bytes.resize(at + 10);
    expectRefused(recording, "cut-header", at, "inside a record header");
  }
}

TEST(OniValidation, BadNodeType) {
  Recording recording;
  const std::size_t typeAt = recording.find(kNodeAdded, kDepthNode).offset + 28 + 4 + 7;
  ASSERT_EQ(getU32(recording.bytes, typeAt), 2u);  // depth
  putU32(recording.bytes, typeAt, 77);
  expectRefused(recording, "type", typeAt, "node type 77");
}

TEST(OniValidation, FieldsLibOniFileInterprets) {
  {
    Recording recording;
    const std::size_t at = recording.propertyData(kGeneralProperty, kDepthNode, "xnMapOutputMode");
    ASSERT_EQ(getU32(recording.bytes, at), 640u);
    putU32(recording.bytes, at, 0);
    expectRefused(recording, "mode", at, "output mode 0 x 480");
  }
  {
    Recording recording;
    const std::size_t at = recording.find(kFrame, kDepthNode).offset + 28 + 8;
    putU32(recording.bytes, at, 13);  // of 12 frames
    expectRefused(recording, "number", at, "frame number 13");
  }
  {
    // 11 frames declared for the depth node, whose seek table has 12 + 1 entries of 20 bytes.
    Recording recording;
    const std::size_t framesAt = recording.find(kNodeAdded, kDepthNode).offset + 28 + 4 + 7 + 8;
    ASSERT_EQ(getU32(recording.bytes, framesAt), 12u);
    putU32(recording.bytes, framesAt, 11);
    const std::size_t table = recording.find(kSeekTable, kDepthNode).offset;
    expectRefused(recording, "seek", table + 16, "seek table of 260 bytes, expected 240");
  }
  {
    Recording recording;
    const std::size_t at = recording.propertyData(kStringProperty, 1, "USBPath");
    const std::uint32_t size = getU32(recording.bytes, at - 4);
    recording.bytes.at(at + size - 1) = 'x';  // its NUL
    expectRefused(recording, "string", at, "no terminating NUL");
  }
}

}  // namespace
