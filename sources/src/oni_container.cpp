// Validation of `.oni` recordings against what libOniFile (OpenNI2 2.2, Source/Drivers/OniFile)
// reads from them. References below are to that driver: DataRecords.h/.cpp (record layouts),
// PlayerNode.cpp (the player), PlayerDevice.cpp (properties), PlayerCodecFactory.cpp (codecs),
// Formats/XnStreamCompression.cpp (decoders), and to XnLib's XnLinuxStrings.cpp (name hash).

#include "oni_container.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <system_error>
#include <tuple>
#include <utility>
#include <vector>

#include "geomr/core/error.hpp"

namespace geomr::detail {
namespace {

// Layout (all integers little-endian, structures packed).
constexpr std::uint64_t kFileHeaderSize = 24;       // "NI10", version, max timestamp, max node id
constexpr std::uint32_t kRecordMagic = 0x0052494E;  // "NIR\0"
constexpr std::uint32_t kRecordHeaderSize = 28;     // magic, type, node, fields, payload, undo64
constexpr std::uint32_t kLegacyRecordHeaderSize = 24;  // undo position of 32 bits (< 1.0.1.0)
constexpr std::uint64_t kSeekEntrySize = 20;           // timestamp64, configuration, position64
constexpr std::uint64_t kLegacySeekEntrySize = 16;     // timestamp64, configuration, position32

// Limits of libOniFile's player (PlayerNode.cpp, DataRecords.h).
constexpr std::uint32_t kMaxNameLength = 80;  // XN_MAX_NAME_LENGTH, terminating NUL included
constexpr std::uint64_t kDataMaxSize = 1600 * 1200 * 3;  // DATA_MAX_SIZE: decoded frame buffer
/// RECORD_MAX_SIZE: the one buffer every record's header, fields and payload are read into.
constexpr std::uint64_t kRecordMaxSize =
    kRecordHeaderSize + (kMaxNameLength + 1) + 8 + 4 + kDataMaxSize;
/// GeoMR's bound on the header's largest node id. libOniFile allocates a node table of that
/// many entries plus one (none at all for 0xFFFFFFFF); recorders number their nodes from 1.
constexpr std::uint32_t kMaxNodeId = 1000;

enum RecordType : std::uint32_t {
  kNodeAdded1004 = 0x02,  // node-added record of format 1.0.0.4
  kIntProperty = 0x03,
  kRealProperty = 0x04,
  kStringProperty = 0x05,
  kGeneralProperty = 0x06,
  kNodeRemoved = 0x07,
  kNodeDataBegin = 0x08,
  kNodeStateReady = 0x09,
  kNewData = 0x0A,
  kEnd = 0x0B,
  kNodeAdded1005 = 0x0C,  // node-added record of format 1.0.0.5
  kNodeAdded = 0x0D,
  kSeekTable = 0x0E,
};

std::string recordKind(std::uint32_t type) {
  switch (type) {
    case kNodeAdded1004:
    case kNodeAdded1005:
    case kNodeAdded:
      return "node-added";
    case kIntProperty:
      return "integer-property";
    case kRealProperty:
      return "real-property";
    case kStringProperty:
      return "string-property";
    case kGeneralProperty:
      return "general-property";
    case kNodeRemoved:
      return "node-removed";
    case kNodeDataBegin:
      return "data-begin";
    case kNodeStateReady:
      return "state-ready";
    case kNewData:
      return "frame";
    case kEnd:
      return "end";
    case kSeekTable:
      return "seek-table";
  }
  return {};
}

// OpenNI 1 node types (XnProductionNodeType): 1 device ... 16 script. Only depth, image and IR
// nodes carry frames in libOniFile (PlayerNode::IsTypeGenerator).
constexpr std::uint32_t kNodeDevice = 1;
constexpr std::uint32_t kNodeDepth = 2;
constexpr std::uint32_t kNodeImage = 3;
constexpr std::uint32_t kNodeIr = 5;
constexpr std::uint32_t kLastNodeType = 16;

bool isGenerator(std::uint32_t nodeType) {
  return nodeType == kNodeDepth || nodeType == kNodeImage || nodeType == kNodeIr;
}

std::string nodeTypeName(std::uint32_t nodeType) {
  switch (nodeType) {
    case kNodeDevice:
      return "device";
    case kNodeDepth:
      return "depth";
    case kNodeImage:
      return "image";
    case kNodeIr:
      return "IR";
  }
  return "type " + std::to_string(nodeType);
}

constexpr std::uint32_t fourCc(char a, char b, char c, char d) {
  return static_cast<std::uint32_t>(a) | static_cast<std::uint32_t>(b) << 8 |
         static_cast<std::uint32_t>(c) << 16 | static_cast<std::uint32_t>(d) << 24;
}
// Codecs of PlayerCodecFactory::Create (XnCodecIDs.h).
constexpr std::uint32_t kCodecUncompressed = fourCc('N', 'O', 'N', 'E');
constexpr std::uint32_t kCodec16z = fourCc('1', '6', 'z', 'P');
constexpr std::uint32_t kCodec16zTables = fourCc('1', '6', 'z', 'T');
constexpr std::uint32_t kCodec8z = fourCc('I', 'm', '8', 'z');
constexpr std::uint32_t kCodecJpeg = fourCc('J', 'P', 'E', 'G');

bool isSupportedCodec(std::uint32_t codec) {
  return codec == kCodecUncompressed || codec == kCodec16z || codec == kCodec16zTables ||
         codec == kCodec8z || codec == kCodecJpeg;
}

std::string hexByte(unsigned value) {
  char text[8];
  std::snprintf(text, sizeof text, "0x%02X", value & 0xFFu);
  return text;
}

std::string codecName(std::uint32_t codec) {
  std::string name;
  for (int i = 0; i < 4; ++i) {
    const unsigned c = (codec >> (8 * i)) & 0xFFu;
    if (c < 0x20 || c > 0x7E) {
      char text[16];
      std::snprintf(text, sizeof text, "0x%08X", static_cast<unsigned>(codec));
      return text;
    }
    name += static_cast<char>(c);
  }
  return name;
}

// OniPixelFormat values the JPEG codec accepts (PlayerCodecFactory::Create), and the formats
// PlayerDevice gives a node before any pixel-format property.
constexpr std::uint32_t kPixelDepth1Mm = 100;
constexpr std::uint32_t kPixelRgb888 = 200;
constexpr std::uint32_t kPixelGray8 = 202;
constexpr std::uint32_t kPixelGray16 = 203;

/// OniPixelFormat of an OpenNI 1 xnPixelFormat value (PlayerDevice::OnNodeIntPropChanged), 0
/// for a value libOniFile rejects.
std::uint32_t pixelFormatOfXn(std::uint64_t value) {
  switch (value) {
    case 1:  // RGB24
      return kPixelRgb888;
    case 2:  // YUV422
      return 201;
    case 3:  // GRAYSCALE_8_BIT
      return kPixelGray8;
    case 4:  // GRAYSCALE_16_BIT
      return kPixelGray16;
    case 5:  // MJPEG
      return 204;
  }
  return 0;
}

/// Size of the structure libOniFile reads from a general property, 0 for other properties.
std::size_t structureSize(const std::string& name) {
  if (name == "xnMapOutputMode") return 12;  // XnMapOutputMode: x, y, fps (32 bits each)
  if (name == "xnCropping") return 12;       // XnCropping: enabled (32 bits), 4 x 16 bits
  if (name == "xnFOV") return 16;            // XnFieldOfView: two doubles
  if (name == "xnRealWorldTranslationData") return 24;  // three doubles
  return 0;
}

std::uint64_t littleEndian(const std::string& bytes, std::size_t at, int count) {
  std::uint64_t value = 0;
  for (int i = count - 1; i >= 0; --i) {
    value = value << 8 | static_cast<unsigned char>(bytes[at + static_cast<std::size_t>(i)]);
  }
  return value;
}

struct Version {
  unsigned major = 0;
  unsigned minor = 0;
  unsigned maintenance = 0;
  unsigned build = 0;

  bool operator<(const Version& o) const {
    return std::tie(major, minor, maintenance, build) <
           std::tie(o.major, o.minor, o.maintenance, o.build);
  }
  std::string text() const {
    return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(maintenance) +
           "." + std::to_string(build);
  }
};
constexpr Version kOldestVersion{1, 0, 0, 4};  // PlayerNode::OLDEST_SUPPORTED_FILE_FORMAT_VERSION
constexpr Version kVersion64{1, 0, 1, 0};      // FIRST_FILESIZE64BIT_FILE_FORMAT_VERSION, newest

/// The header of one record, as libOniFile's Record reads it.
struct Record {
  std::uint64_t offset = 0;  ///< byte of the file where the record starts
  std::uint32_t type = 0;
  std::uint32_t nodeId = 0;
  std::uint32_t fieldsSize = 0;   ///< header and fields, bytes
  std::uint32_t payloadSize = 0;  ///< bytes after the fields
};

/// A node as libOniFile's player keeps it (PlayerNode::PlayerNodeInfo, PlayerSource).
struct Node {
  std::uint32_t id = 0;
  std::uint64_t addedAt = 0;  ///< offset of its node-added record
  std::string name;
  std::uint32_t type = 0;
  std::uint32_t codec = 0;
  std::uint32_t frames = 0;       ///< the player's frame count: declared, 0 for non-generators
  std::uint32_t pixelFormat = 0;  ///< OniPixelFormat
  bool stateReady = false;
  bool hasOutputMode = false;  ///< an xnMapOutputMode property was seen
  bool hasMaxDepth = false;    ///< an xnDeviceMaxDepth property was seen (16zT needs it)
};

/// Output size of libOniFile's 8z decoder (XnStreamUncompressImage8Z) for `payload`: that
/// decoder writes into its 5.76 MB frame buffer without a bound. std::nullopt when its codes run
/// past the end of the payload (the decoder would read on into whatever follows).
std::optional<std::uint64_t> decoded8zSize(const std::string& payload) {
  const std::size_t n = payload.size();
  if (n == 0) return 0;  // refused by the decoder
  auto byte = [&](std::size_t i) { return static_cast<unsigned char>(payload[i]); };
  std::uint64_t out = 1;
  std::size_t i = 1;
  while (i != n) {
    const unsigned code = byte(i);
    if (code < 0xE0) {  // two differences, or one and a full value
      ++out;
      const unsigned low = code & 0x0Fu;
      if (low == 0x0F) {
        if (++i >= n) return std::nullopt;
        ++out;
      } else if (low != 0x0D) {
        ++out;
      }
      ++i;
    } else if (code >= 0xF0) {  // a full value split over two bytes, then as above
      if (++i >= n) return std::nullopt;
      ++out;
      const unsigned low = byte(i) & 0x0Fu;
      if (low == 0x0F) {
        if (++i >= n) return std::nullopt;
        ++out;
      } else if (low != 0x0D) {
        ++out;
      }
      ++i;
    } else {  // a run of repeated pairs
      out += 2 * (code - 0xE0);
      ++i;
    }
  }
  return out;
}

class ContainerValidator {
 public:
  explicit ContainerValidator(std::string path);
  void run();

 private:
  class Fields;

  void readFileHeader();
  void readRecords();
  Record readRecordHeader(std::uint64_t at);
  void checkRecord(std::size_t index);
  void checkNodeAdded(std::size_t index, Fields& fields);
  std::uint32_t framesFromDataBegin(std::size_t nodeRecordIndex);
  void checkSeekTable(const Node& node, std::uint64_t position, const Record& nodeRecord,
                      std::uint64_t positionAt);
  void checkProperty(const Record& record, Fields& fields);
  void checkIntProperty(Node& node, const Record& record, const std::string& name,
                        std::uint64_t value, std::uint64_t valueAt);
  void checkGeneralProperty(Node& node, const Record& record, const std::string& name,
                            const std::string& data, std::uint64_t dataAt);
  void checkStateReady(const Record& record);
  void checkFrame(const Record& record, Fields& fields);
  void checkEnd(const Record& record);
  Node& liveNode(const Record& record);
  const Record* recordAt(std::uint64_t offset) const;
  std::string read(std::uint64_t offset, std::uint64_t count);

  [[noreturn]] void fail(std::uint64_t byte, const std::string& what) const;
  [[noreturn]] void fail(const Record& record, std::uint64_t byte, const std::string& what) const;

  std::string mPath;
  std::ifstream mFile;
  std::uint64_t mFileSize = 0;
  bool mLegacy = false;  ///< format before 1.0.1.0: 32-bit offsets
  std::uint32_t mHeaderSize = kRecordHeaderSize;
  std::uint64_t mMaxTimestamp = 0;
  std::uint32_t mMaxNodeId = 0;
  std::vector<Record> mRecords;                ///< in file order, the end record last
  std::vector<Node> mNodes;                    ///< every node added, in file order
  std::map<std::uint32_t, std::size_t> mLive;  ///< node id -> index in mNodes, until removed
  bool mDataBegun = false;
};

/// The fields of one record (after its header, up to its fields size), read the way
/// DataRecords.cpp decodes them but never past their end.
class ContainerValidator::Fields {
 public:
  Fields(const ContainerValidator& owner, const Record& record, std::string bytes)
      : mOwner(owner), mRecord(record), mBytes(std::move(bytes)) {}

  /// File offset of the next field.
  std::uint64_t at() const { return mRecord.offset + mOwner.mHeaderSize + mPos; }

  std::uint64_t integer(int bytes, const std::string& what) {
    const std::size_t from = take(static_cast<std::size_t>(bytes), what);
    return littleEndian(mBytes, from, bytes);
  }
  std::uint32_t u32(const std::string& what) {
    return static_cast<std::uint32_t>(integer(4, what));
  }
  std::uint64_t u64(const std::string& what) { return integer(8, what); }

  std::string bytes(std::uint64_t count, const std::string& what) {
    const std::size_t from = take(count, what);
    return mBytes.substr(from, static_cast<std::size_t>(count));
  }

  /// A node or property name as Record::WriteString stores it: a 32-bit length counting the
  /// terminating NUL, then the characters. libOniFile hashes property names with xnOSStrCRC32,
  /// which indexes its CRC table with the sign-extended character: a byte >= 0x80 is a read
  /// gigabytes out of bounds. Recorders write identifiers, so names must be printable ASCII.
  std::string name(const std::string& what) {
    const std::uint64_t lengthAt = at();
    const std::uint32_t length = u32(what + " length");
    if (length == 0 || length > kMaxNameLength) {
      mOwner.fail(mRecord, lengthAt,
                  what + " of " + std::to_string(length) + " bytes, expected 1 to " +
                      std::to_string(kMaxNameLength) + " (terminating NUL included)");
    }
    const std::uint64_t textAt = at();
    std::string text = bytes(length, what);
    if (text.back() != '\0') {
      mOwner.fail(mRecord, textAt + length - 1, what + " is not NUL-terminated");
    }
    text.pop_back();
    for (std::size_t i = 0; i < text.size(); ++i) {
      const auto c = static_cast<unsigned char>(text[i]);
      if (c < 0x20 || c > 0x7E) {
        mOwner.fail(mRecord, textAt + i,
                    what + " holds byte " + hexByte(c) + " (expected printable ASCII)");
      }
    }
    return text;
  }

 private:
  std::size_t take(std::uint64_t count, const std::string& what) {
    if (count > mBytes.size() - mPos) {
      mOwner.fail(mRecord, at(),
                  "the record's fields (" + std::to_string(mRecord.fieldsSize) +
                      " bytes with its header) end before its " + what + " (" +
                      std::to_string(count) + " bytes)");
    }
    const std::size_t from = mPos;
    mPos += static_cast<std::size_t>(count);
    return from;
  }

  const ContainerValidator& mOwner;
  const Record& mRecord;
  std::string mBytes;
  std::size_t mPos = 0;
};

ContainerValidator::ContainerValidator(std::string path) : mPath(std::move(path)) {
  std::error_code ec;
  mFileSize = std::filesystem::file_size(mPath, ec);
  mFile.open(mPath, std::ios::binary);
  if (ec || !mFile) throw InputError("cannot read OpenNI2 recording '" + mPath + "'");
}

void ContainerValidator::run() {
  readFileHeader();
  readRecords();
  for (std::size_t i = 0; i < mRecords.size(); ++i) checkRecord(i);
}

void ContainerValidator::fail(std::uint64_t byte, const std::string& what) const {
  throw InputError("OpenNI2 recording '" + mPath + "': byte " + std::to_string(byte) + ": " + what);
}

void ContainerValidator::fail(const Record& record, std::uint64_t byte,
                              const std::string& what) const {
  const std::string kind = recordKind(record.type);
  throw InputError("OpenNI2 recording '" + mPath + "': byte " + std::to_string(byte) + " (" +
                   (kind.empty() ? std::string() : kind + " ") + "record at byte " +
                   std::to_string(record.offset) + "): " + what);
}

std::string ContainerValidator::read(std::uint64_t offset, std::uint64_t count) {
  std::string bytes(static_cast<std::size_t>(count), '\0');
  mFile.clear();
  mFile.seekg(static_cast<std::streamoff>(offset));
  mFile.read(bytes.data(), static_cast<std::streamsize>(count));
  if (!mFile || static_cast<std::uint64_t>(mFile.gcount()) != count) {
    fail(offset, "cannot read " + std::to_string(count) + " bytes (file changed while read?)");
  }
  return bytes;
}

void ContainerValidator::readFileHeader() {
  const std::string magic = read(0, std::min<std::uint64_t>(mFileSize, 4));
  if (magic != std::string("NI10").substr(0, magic.size()) || mFileSize == 0) {
    fail(0, "not an OpenNI recording (no 'NI10' signature)");
  }
  if (mFileSize < kFileHeaderSize) {
    fail(0, "the file has " + std::to_string(mFileSize) + " bytes, less than the " +
                std::to_string(kFileHeaderSize) + "-byte file header (truncated recording?)");
  }
  const std::string header = read(0, kFileHeaderSize);
  const Version version{static_cast<unsigned char>(header[4]),
                        static_cast<unsigned char>(header[5]),
                        static_cast<unsigned>(littleEndian(header, 6, 2)),
                        static_cast<unsigned>(littleEndian(header, 8, 4))};
  if (version < kOldestVersion || kVersion64 < version) {
    fail(4, "file format version " + version.text() + ", libOniFile reads " +
                kOldestVersion.text() + " to " + kVersion64.text());
  }
  mLegacy = version < kVersion64;
  mHeaderSize = mLegacy ? kLegacyRecordHeaderSize : kRecordHeaderSize;
  mMaxTimestamp = littleEndian(header, 12, 8);
  mMaxNodeId = static_cast<std::uint32_t>(littleEndian(header, 20, 4));
  if (mMaxNodeId > kMaxNodeId) {
    fail(20, "largest node id " + std::to_string(mMaxNodeId) + ", expected at most " +
                 std::to_string(kMaxNodeId));
  }
}

// The player reads records one after another from the file header on (PlayerNode::
// ProcessRecord): header, then fields, then the payload of a frame or seek-table record. Other
// record types have none (recorders write 0, and the player ignores the field).
void ContainerValidator::readRecords() {
  std::uint64_t at = kFileHeaderSize;
  while (true) {
    if (mFileSize - at < mHeaderSize) {
      fail(at, at == mFileSize ? "the file ends without an end record (truncated recording?)"
                               : "the file ends inside a record header (truncated recording?)");
    }
    const Record record = readRecordHeader(at);
    mRecords.push_back(record);
    if (record.type == kEnd) return;
    at += std::uint64_t{record.fieldsSize} + record.payloadSize;
  }
}

Record ContainerValidator::readRecordHeader(std::uint64_t at) {
  const std::string header = read(at, mHeaderSize);
  const auto magic = static_cast<std::uint32_t>(littleEndian(header, 0, 4));
  if (magic != kRecordMagic) {
    fail(at, "no record signature 'NIR' where a record starts (corrupt recording)");
  }
  Record record;
  record.offset = at;
  record.type = static_cast<std::uint32_t>(littleEndian(header, 4, 4));
  record.nodeId = static_cast<std::uint32_t>(littleEndian(header, 8, 4));
  record.fieldsSize = static_cast<std::uint32_t>(littleEndian(header, 12, 4));
  record.payloadSize = static_cast<std::uint32_t>(littleEndian(header, 16, 4));
  if (recordKind(record.type).empty()) {
    fail(record, at + 4, "unknown record type " + std::to_string(record.type));
  }
  const std::uint64_t left = mFileSize - at;
  if (record.fieldsSize < mHeaderSize || record.fieldsSize > left ||
      record.fieldsSize > kRecordMaxSize) {
    fail(record, at + 12,
         "fields size " + std::to_string(record.fieldsSize) + ", expected " +
             std::to_string(mHeaderSize) + " to " + std::to_string(std::min(left, kRecordMaxSize)) +
             " bytes (" + std::to_string(left) + " left in the file, " +
             std::to_string(kRecordMaxSize) + " in libOniFile's record buffer)");
  }
  if (record.type != kNewData && record.type != kSeekTable) {
    if (record.payloadSize != 0) {
      fail(record, at + 16,
           "payload of " + std::to_string(record.payloadSize) +
               " bytes on a record type that has none");
    }
  } else if (record.payloadSize > left - record.fieldsSize ||
             std::uint64_t{record.fieldsSize} + record.payloadSize > kRecordMaxSize) {
    fail(record, at + 16,
         "payload of " + std::to_string(record.payloadSize) + " bytes, expected at most " +
             std::to_string(std::min(left, kRecordMaxSize) - record.fieldsSize) + " (" +
             std::to_string(left - record.fieldsSize) + " left in the file, " +
             std::to_string(kRecordMaxSize) + " in libOniFile's record buffer)");
  }
  return record;
}

void ContainerValidator::checkRecord(std::size_t index) {
  const Record& record = mRecords[index];
  // libOniFile looks every node id up in its table (PlayerNode::GetPlayerNodeInfo).
  if (record.type != kEnd && record.nodeId > mMaxNodeId) {
    fail(record, record.offset + 8,
         "node id " + std::to_string(record.nodeId) + " exceeds the file header's largest, " +
             std::to_string(mMaxNodeId));
  }
  Fields fields(*this, record, read(record.offset + mHeaderSize, record.fieldsSize - mHeaderSize));
  switch (record.type) {
    case kNodeAdded1004:
    case kNodeAdded1005:
    case kNodeAdded:
      checkNodeAdded(index, fields);
      break;
    case kIntProperty:
    case kRealProperty:
    case kStringProperty:
    case kGeneralProperty:
      checkProperty(record, fields);
      break;
    case kNodeRemoved:
      liveNode(record);
      mLive.erase(record.nodeId);
      break;
    case kNodeDataBegin: {
      const Node& node = liveNode(record);
      if (!isGenerator(node.type)) {
        fail(record, record.offset + 8,
             "data begins for " + nodeTypeName(node.type) + " node " + std::to_string(node.id));
      }
      fields.u32("frame count");
      fields.u64("largest timestamp");
      mDataBegun = true;
      break;
    }
    case kNodeStateReady:
      checkStateReady(record);
      break;
    case kNewData:
      checkFrame(record, fields);
      break;
    case kSeekTable:
      // Skipped by the player here; read, and checked, through the node-added record.
      break;
    case kEnd:
      checkEnd(record);
      break;
  }
}

void ContainerValidator::checkNodeAdded(std::size_t index, Fields& fields) {
  const Record& record = mRecords[index];
  Node node;
  node.id = record.nodeId;
  node.addedAt = record.offset;
  node.name = fields.name("node name");
  const std::uint64_t typeAt = fields.at();
  node.type = fields.u32("node type");
  const std::uint64_t codecAt = fields.at();
  node.codec = fields.u32("codec");
  std::uint32_t declaredFrames = 0;
  if (record.type != kNodeAdded1004) {
    declaredFrames = fields.u32("frame count");
    fields.u64("smallest timestamp");
    fields.u64("largest timestamp");
  }
  std::uint64_t seekTable = 0;
  const std::uint64_t seekTableAt = fields.at();
  if (record.type == kNodeAdded) {
    seekTable = mLegacy ? fields.u32("seek table position") : fields.u64("seek table position");
  }

  if (node.type < kNodeDevice || node.type > kLastNodeType) {
    fail(record, typeAt, "node type " + std::to_string(node.type) + ", expected 1 to 16");
  }
  if (const auto live = mLive.find(node.id); live != mLive.end()) {
    fail(record, record.offset + 8,
         "node " + std::to_string(node.id) + " is added again (first at byte " +
             std::to_string(mNodes[live->second].addedAt) + ")");
  }
  if (isGenerator(node.type)) {
    // Frames of a generator whose codec libOniFile does not create go to a null codec.
    if (!isSupportedCodec(node.codec)) {
      fail(record, codecAt,
           "codec '" + codecName(node.codec) + "' for " + nodeTypeName(node.type) + " node " +
               std::to_string(node.id) + ", expected one of NONE, 16zP, 16zT, Im8z, JPEG");
    }
    node.frames = record.type == kNodeAdded1004 ? framesFromDataBegin(index) : declaredFrames;
    node.pixelFormat = node.type == kNodeDepth   ? kPixelDepth1Mm
                       : node.type == kNodeImage ? kPixelRgb888
                                                 : kPixelGray16;
  }
  mLive[node.id] = mNodes.size();
  mNodes.push_back(node);
  // PlayerNode::HandleNodeAddedRecord reads the seek table for any node declaring frames.
  if (declaredFrames > 0 && seekTable != 0) {
    checkSeekTable(node, seekTable, record, seekTableAt);
  }
}

// Format 1.0.0.4 keeps a node's frame count in its data-begin record, which the player finds by
// reading on (PlayerNode::HandleNodeAdded_1_0_0_4_Record, SeekToRecordByType).
std::uint32_t ContainerValidator::framesFromDataBegin(std::size_t nodeRecordIndex) {
  const std::uint32_t id = mRecords[nodeRecordIndex].nodeId;
  for (std::size_t i = nodeRecordIndex + 1; i < mRecords.size(); ++i) {
    const Record& r = mRecords[i];
    if (r.type != kNodeDataBegin || r.nodeId != id) continue;
    // A data-begin record too short for its count is reported when it is checked.
    if (r.fieldsSize < mHeaderSize + 4) return 0;
    return static_cast<std::uint32_t>(littleEndian(read(r.offset + mHeaderSize, 4), 0, 4));
  }
  return 0;
}

const Record* ContainerValidator::recordAt(std::uint64_t offset) const {
  const auto it =
      std::lower_bound(mRecords.begin(), mRecords.end(), offset,
                       [](const Record& r, std::uint64_t value) { return r.offset < value; });
  return it != mRecords.end() && it->offset == offset ? &*it : nullptr;
}

// PlayerNode::HandleDataIndexRecord: one entry per frame plus one, read into an array of that
// size. Entries 1..frames locate the frame records (used when seeking).
void ContainerValidator::checkSeekTable(const Node& node, std::uint64_t position,
                                        const Record& nodeRecord, std::uint64_t positionAt) {
  const Record* table = recordAt(position);
  if (table == nullptr || table->type != kSeekTable || table->nodeId != node.id) {
    fail(nodeRecord, positionAt,
         "seek table position " + std::to_string(position) +
             " is not a seek-table record of node " + std::to_string(node.id));
  }
  const std::uint64_t entrySize = mLegacy ? kLegacySeekEntrySize : kSeekEntrySize;
  const std::uint64_t expected = (std::uint64_t{node.frames} + 1) * entrySize;
  if (table->payloadSize != expected) {
    fail(*table, table->offset + 16,
         "seek table of " + std::to_string(table->payloadSize) + " bytes, expected " +
             std::to_string(expected) + " for the " + std::to_string(node.frames) +
             " frames of node " + std::to_string(node.id));
  }
  const std::uint64_t entriesAt = table->offset + table->fieldsSize;
  const std::string entries = read(entriesAt, table->payloadSize);
  for (std::uint64_t i = 1; i <= node.frames; ++i) {
    const std::size_t at = static_cast<std::size_t>(i * entrySize + 12);
    const std::uint64_t framePosition = littleEndian(entries, at, mLegacy ? 4 : 8);
    const Record* frame = recordAt(framePosition);
    if (frame == nullptr || frame->type != kNewData || frame->nodeId != node.id) {
      fail(*table, entriesAt + at,
           "seek table entry " + std::to_string(i) + " points to byte " +
               std::to_string(framePosition) + ", not to a frame record of node " +
               std::to_string(node.id));
    }
  }
}

Node& ContainerValidator::liveNode(const Record& record) {
  const auto live = mLive.find(record.nodeId);
  if (live == mLive.end()) {
    fail(record, record.offset + 8,
         "node " + std::to_string(record.nodeId) + " was not added (or was removed)");
  }
  return mNodes[live->second];
}

// DataRecords.cpp GeneralPropRecord::Decode: name, 32-bit data size, data. libOniFile reads an
// integer or real value as 8 bytes and a string value up to its NUL, whatever the size says.
void ContainerValidator::checkProperty(const Record& record, Fields& fields) {
  Node& node = liveNode(record);
  const std::string name = fields.name("property name");
  const std::uint64_t sizeAt = fields.at();
  const std::uint32_t size = fields.u32("property size");
  const std::uint64_t dataAt = fields.at();
  const std::string data = fields.bytes(size, "property data");
  switch (record.type) {
    case kIntProperty:
    case kRealProperty:
      if (size != 8) {
        fail(record, sizeAt,
             "property '" + name + "' of " + std::to_string(size) + " bytes, expected 8");
      }
      if (record.type == kIntProperty) {
        checkIntProperty(node, record, name, littleEndian(data, 0, 8), dataAt);
      }
      break;
    case kStringProperty:
      if (data.find('\0') == std::string::npos) {
        fail(record, dataAt, "string property '" + name + "' has no terminating NUL");
      }
      break;
    default:
      checkGeneralProperty(node, record, name, data, dataAt);
      break;
  }
}

// PlayerDevice::OnNodeIntPropChanged, for the properties libOniFile interprets.
void ContainerValidator::checkIntProperty(Node& node, const Record& record, const std::string& name,
                                          std::uint64_t value, std::uint64_t valueAt) {
  if (!isGenerator(node.type)) return;  // no source: ignored
  if (name == "RequiredDataSize" || name == "oniRequiredFrameSize") {
    // The size of every frame buffer of the stream, as an int.
    if (value > kDataMaxSize) {
      fail(record, valueAt,
           "required frame size " + std::to_string(value) + ", expected at most " +
               std::to_string(kDataMaxSize) + " (libOniFile's frame buffer)");
    }
  } else if (name == "xnPixelFormat") {
    // Depth streams take DEPTH_1_MM whatever the value.
    node.pixelFormat = node.type == kNodeDepth ? kPixelDepth1Mm : pixelFormatOfXn(value);
    if (node.pixelFormat == 0) {
      fail(record, valueAt, "xnPixelFormat " + std::to_string(value) + ", expected 1 to 5");
    }
  } else if (name == "oniPixelFormat") {
    node.pixelFormat = static_cast<std::uint32_t>(value);
  } else if (name == "xnDeviceMaxDepth") {
    node.hasMaxDepth = true;
  }
}

// PlayerNode::HandleGeneralPropRecord and PlayerDevice::OnNodeGeneralPropChanged read these
// general properties as structures.
void ContainerValidator::checkGeneralProperty(Node& node, const Record& record,
                                              const std::string& name, const std::string& data,
                                              std::uint64_t dataAt) {
  const std::size_t expected = structureSize(name);
  if (expected == 0) return;
  if (data.size() != expected) {
    fail(record, dataAt - 4,
         "property '" + name + "' of " + std::to_string(data.size()) + " bytes, expected " +
             std::to_string(expected));
  }
  if (name != "xnMapOutputMode") return;
  // Frame sizes (x * y * bytes per pixel) are ints in OpenNI2, and a frame larger than the
  // decoded-frame buffer cannot be played.
  const std::uint64_t x = littleEndian(data, 0, 4);
  const std::uint64_t y = littleEndian(data, 4, 4);
  if (x == 0 || y == 0 || x * y > kDataMaxSize) {
    fail(record, dataAt,
         "output mode " + std::to_string(x) + " x " + std::to_string(y) +
             ", expected at least 1 x 1 and at most " + std::to_string(kDataMaxSize) + " pixels");
  }
  node.hasOutputMode = true;
}

// PlayerNode::HandleNodeStateReadyRecord creates a generator's codec (PlayerCodecFactory).
void ContainerValidator::checkStateReady(const Record& record) {
  Node& node = liveNode(record);
  if (isGenerator(node.type) && !node.stateReady) {
    const std::string which = "node " + std::to_string(node.id) + " ('" + node.name + "')";
    if (!node.hasOutputMode) {
      fail(record, record.offset,
           which +
               " has no xnMapOutputMode property before it is ready (its frames would have "
               "no size)");
    }
    if (node.codec == kCodec16zTables && !node.hasMaxDepth) {
      fail(record, record.offset,
           which + " uses codec 16zT without an xnDeviceMaxDepth property before it is ready");
    }
    if (node.codec == kCodecJpeg && node.pixelFormat != kPixelRgb888 &&
        node.pixelFormat != kPixelGray8) {
      fail(record, record.offset,
           which + " uses codec JPEG for pixel format " + std::to_string(node.pixelFormat) +
               ", expected RGB888 (200) or GRAY8 (202)");
    }
  }
  node.stateReady = true;
}

// PlayerNode::HandleNewDataRecord: timestamp and frame number, then the payload goes to the
// node's codec.
void ContainerValidator::checkFrame(const Record& record, Fields& fields) {
  Node& node = liveNode(record);
  const std::string which = "node " + std::to_string(node.id) + " ('" + node.name + "')";
  if (!isGenerator(node.type)) {
    fail(record, record.offset + 8,
         "frame for " + nodeTypeName(node.type) + " " + which + ", which has no frames");
  }
  if (!node.stateReady) {
    fail(record, record.offset + 8, "frame for " + which + " before its state-ready record");
  }
  const std::uint64_t timestampAt = fields.at();
  const std::uint64_t timestamp = fields.u64("timestamp");
  const std::uint64_t numberAt = fields.at();
  const std::uint32_t number = fields.u32("frame number");
  if (timestamp > mMaxTimestamp) {
    fail(record, timestampAt,
         "timestamp " + std::to_string(timestamp) + " exceeds the file header's largest, " +
             std::to_string(mMaxTimestamp));
  }
  if (number > node.frames) {
    fail(record, numberAt,
         "frame number " + std::to_string(number) + " exceeds the " + std::to_string(node.frames) +
             " frames of " + which);
  }
  if (node.codec == kCodec8z) {
    const std::uint64_t payloadAt = record.offset + record.fieldsSize;
    const std::optional<std::uint64_t> size = decoded8zSize(read(payloadAt, record.payloadSize));
    if (!size || *size > kDataMaxSize) {
      fail(record, payloadAt,
           size ? "8z frame decodes to " + std::to_string(*size) + " bytes, more than the " +
                      std::to_string(kDataMaxSize) + " of libOniFile's frame buffer"
                : std::string("8z frame codes run past the end of the frame"));
    }
  }
}

// PlayerNode::HandleEndRecord refuses a recording without data; every node added must have been
// made ready (HandleNodeAddedImpl reads on until it is).
void ContainerValidator::checkEnd(const Record& record) {
  if (!mDataBegun) fail(record, record.offset, "the recording ends before any data begins");
  for (const auto& [id, i] : mLive) {
    if (!mNodes[i].stateReady) {
      fail(record, record.offset,
           "the recording ends before node " + std::to_string(id) + " ('" + mNodes[i].name +
               "') is ready");
    }
  }
}

}  // namespace

void validateOniContainer(const std::string& path) { ContainerValidator(path).run(); }

}  // namespace geomr::detail
