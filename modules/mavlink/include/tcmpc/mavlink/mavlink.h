// MAVLink v2 codec for the PX4 offboard link: message structs, frame encoder and a
// tolerant stream parser. Pure: no sockets, no clock, no globals (CONVENTIONS "pure core").
// Facts (offsets, lengths, CRC_EXTRA, known frames) from MAVLink common.xml.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace tcmpc::mavlink {

constexpr uint8_t kStxV2 = 0xFD;             ///< MAVLink v2 start byte
constexpr uint8_t kStxV1 = 0xFE;             ///< MAVLink v1 start byte (skipped, counted)
constexpr uint8_t kIncompatSigned = 0x01;    ///< incompat flag: 13 signature bytes follow the CRC
constexpr std::size_t kHeaderLen = 10;       ///< FD len incompat compat seq sys comp msgid[3]
constexpr std::size_t kCrcLen = 2;           ///< CRC-16/MCRF4XX, little endian
constexpr std::size_t kSignatureLen = 13;    ///< link id (1) + timestamp (6) + signature (6)
constexpr std::size_t kMaxPayloadLen = 255;  ///< len is one byte
/// Longest v2 frame on the wire (signed, 255-byte payload).
constexpr std::size_t kMaxFrameLen = kHeaderLen + kMaxPayloadLen + kCrcLen + kSignatureLen;

/// One step of CRC-16/MCRF4XX (X.25 polynomial 0x1021 reflected, no final xor).
uint16_t crcAccumulate(uint8_t byte, uint16_t crc);
/// CRC-16/MCRF4XX of n bytes, starting from crc (0xFFFF for a fresh checksum).
uint16_t crc16(const uint8_t* data, std::size_t n, uint16_t crc = 0xFFFF);

/// What the codec knows of a message id: full payload length (with extensions), the
/// minimum (base, no extensions) length and the CRC_EXTRA seed byte.
struct MessageInfo {
  uint32_t id{0};
  uint8_t len{0};
  uint8_t min_len{0};
  uint8_t crc_extra{0};
};
/// The table entry of msgid, or nullptr when this codec does not know the message.
const MessageInfo* messageInfo(uint32_t msgid);

/// HEARTBEAT (0), len 9, CRC_EXTRA 50.
struct Heartbeat {
  static constexpr uint32_t kId = 0;
  uint32_t custom_mode{0};   // autopilot specific; PX4: main mode bits 16..23, sub mode 24..31
  uint8_t type{0};           // MAV_TYPE (6 = GCS, 2 = quadrotor)
  uint8_t autopilot{0};      // MAV_AUTOPILOT (8 = invalid/none, 12 = PX4)
  uint8_t base_mode{0};      // MAV_MODE_FLAG bits
  uint8_t system_status{0};  // MAV_STATE
  uint8_t mavlink_version{3};

  /// Every field with its payload byte offset, once: pack() and the decoders visit it.
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v(0, s.custom_mode);
    v(4, s.type);
    v(5, s.autopilot);
    v(6, s.base_mode);
    v(7, s.system_status);
    v(8, s.mavlink_version);
  }
};

/// ATTITUDE (30), len 28, CRC_EXTRA 39. Angles rad, rates rad/s.
struct Attitude {
  static constexpr uint32_t kId = 30;
  uint32_t time_boot_ms{0};  // ms since autopilot boot
  float roll{0}, pitch{0}, yaw{0};
  float rollspeed{0}, pitchspeed{0}, yawspeed{0};

  /// Every field with its payload byte offset, once: pack() and the decoders visit it.
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v(0, s.time_boot_ms);
    v(4, s.roll);
    v(8, s.pitch);
    v(12, s.yaw);
    v(16, s.rollspeed);
    v(20, s.pitchspeed);
    v(24, s.yawspeed);
  }
};

/// LOCAL_POSITION_NED (32), len 28, CRC_EXTRA 185. Position m, velocity m/s, NED.
struct LocalPositionNed {
  static constexpr uint32_t kId = 32;
  uint32_t time_boot_ms{0};  // ms since autopilot boot
  float x{0}, y{0}, z{0};
  float vx{0}, vy{0}, vz{0};

  /// Every field with its payload byte offset, once: pack() and the decoders visit it.
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v(0, s.time_boot_ms);
    v(4, s.x);
    v(8, s.y);
    v(12, s.z);
    v(16, s.vx);
    v(20, s.vy);
    v(24, s.vz);
  }
};

/// COMMAND_LONG (76), len 33, CRC_EXTRA 152.
struct CommandLong {
  static constexpr uint32_t kId = 76;
  float param1{0}, param2{0}, param3{0}, param4{0}, param5{0}, param6{0}, param7{0};
  uint16_t command{0};  // MAV_CMD (176 DO_SET_MODE, 400 COMPONENT_ARM_DISARM)
  uint8_t target_system{0};
  uint8_t target_component{0};
  uint8_t confirmation{0};

  /// Every field with its payload byte offset, once: pack() and the decoders visit it.
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v(0, s.param1);
    v(4, s.param2);
    v(8, s.param3);
    v(12, s.param4);
    v(16, s.param5);
    v(20, s.param6);
    v(24, s.param7);
    v(28, s.command);
    v(30, s.target_system);
    v(31, s.target_component);
    v(32, s.confirmation);
  }
};

/// COMMAND_ACK (77), len 10 with extensions (3 without), CRC_EXTRA 143.
struct CommandAck {
  static constexpr uint32_t kId = 77;
  uint16_t command{0};  // MAV_CMD being acknowledged
  uint8_t result{0};    // MAV_RESULT (0 = accepted)
  // Extensions: zero when the sender is older (zero-filled on decode).
  uint8_t progress{0};
  int32_t result_param2{0};
  uint8_t target_system{0};
  uint8_t target_component{0};

  /// Every field with its payload byte offset, once: pack() and the decoders visit it.
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v(0, s.command);
    v(2, s.result);
    v(3, s.progress);
    v(4, s.result_param2);
    v(8, s.target_system);
    v(9, s.target_component);
  }
};

/// SET_POSITION_TARGET_LOCAL_NED (84), len 53, CRC_EXTRA 143. Position m, velocity m/s,
/// acceleration m/s^2, yaw rad, yaw_rate rad/s; type_mask bits ignore fields (0x05C7 =
/// velocity + yaw rate only); coordinate_frame MAV_FRAME (1 LOCAL_NED, 8 BODY_NED).
struct SetPositionTargetLocalNed {
  static constexpr uint32_t kId = 84;
  uint32_t time_boot_ms{0};
  float x{0}, y{0}, z{0};
  float vx{0}, vy{0}, vz{0};
  float afx{0}, afy{0}, afz{0};
  float yaw{0}, yaw_rate{0};
  uint16_t type_mask{0};
  uint8_t target_system{0};
  uint8_t target_component{0};
  uint8_t coordinate_frame{0};

  /// Every field with its payload byte offset, once: pack() and the decoders visit it.
  template <class S, class V>
  static void fields(S& s, V&& v) {
    v(0, s.time_boot_ms);
    v(4, s.x);
    v(8, s.y);
    v(12, s.z);
    v(16, s.vx);
    v(20, s.vy);
    v(24, s.vz);
    v(28, s.afx);
    v(32, s.afy);
    v(36, s.afz);
    v(40, s.yaw);
    v(44, s.yaw_rate);
    v(48, s.type_mask);
    v(50, s.target_system);
    v(51, s.target_component);
    v(52, s.coordinate_frame);
  }
};

/// Full-length little-endian payload of each message (MessageInfo::len bytes written).
void pack(const Heartbeat& m, uint8_t* out);
void pack(const Attitude& m, uint8_t* out);
void pack(const LocalPositionNed& m, uint8_t* out);
void pack(const CommandLong& m, uint8_t* out);
void pack(const CommandAck& m, uint8_t* out);
void pack(const SetPositionTargetLocalNed& m, uint8_t* out);

/// Frames a full-length payload: unsigned v2 header, trailing zero bytes stripped (at least
/// one kept), CRC over bytes 1..9 + payload + CRC_EXTRA. Writes into out, returns the frame
/// length (12 + stripped len). @throws std::invalid_argument if msgid is unknown.
std::size_t encodeFrame(uint32_t msgid, const uint8_t* payload, uint8_t seq, uint8_t sysid,
                        uint8_t compid, std::array<uint8_t, kMaxFrameLen>& out);

/// Encodes one message into a fixed buffer (no heap); returns the frame length.
template <class Msg>
std::size_t encode(const Msg& m, uint8_t seq, uint8_t sysid, uint8_t compid,
                   std::array<uint8_t, kMaxFrameLen>& out) {
  std::array<uint8_t, kMaxPayloadLen> payload{};
  pack(m, payload.data());
  return encodeFrame(Msg::kId, payload.data(), seq, sysid, compid, out);
}

/// Encodes one message as a complete MAVLink v2 frame.
template <class Msg>
std::vector<uint8_t> encode(const Msg& m, uint8_t seq, uint8_t sysid, uint8_t compid) {
  std::array<uint8_t, kMaxFrameLen> buf{};
  const std::size_t n = encode(m, seq, sysid, compid, buf);
  return std::vector<uint8_t>(buf.begin(), buf.begin() + n);
}

/// One v2 frame of a known message id whose CRC checked out.
struct Frame {
  uint32_t msgid{0};
  uint8_t seq{0};
  uint8_t sysid{0};
  uint8_t compid{0};
  uint8_t incompat{0};  // kIncompatSigned if a signature followed (not verified)
  uint8_t compat{0};
  uint8_t wire_len{0};         // payload bytes on the wire (after the sender's zero strip)
  uint16_t checksum{0};        // CRC as received (equal to the computed one)
  std::size_t payload_len{0};  // max(wire_len, full length of msgid)
  std::array<uint8_t, kMaxPayloadLen> payload{};  // zero beyond wire_len
};

/// Parser counters since construction (or reset()).
struct ParserStats {
  uint64_t frames_ok{0};        // known id, CRC good, returned by feed()
  uint64_t crc_errors{0};       // known id, CRC bad; parsing resumes at the next byte
  uint64_t unknown_ids{0};      // v2 frames of ids not in the table: skipped by len
  uint64_t v1_frames{0};        // 0xFE frames: skipped by len
  uint64_t bad_incompat{0};     // incompat flags other than 0x01: dropped like a CRC error
  uint64_t signed_frames{0};    // frames with incompat 0x01 (signature skipped, not checked)
  uint64_t signature_bytes{0};  // signature bytes skipped
  uint64_t bytes_discarded{0};  // bytes skipped while hunting for a start byte
};

/// Tolerant MAVLink v2 stream parser. Feed it byte chunks of any size (UDP datagrams,
/// serial reads); a frame may span calls. Holds at most kMaxFrameLen + 1 bytes. After a bad
/// CRC it rescans from the byte after the start byte, so a corrupt len cannot swallow the
/// frames behind it. Frames of unknown ids and v1 frames cannot be validated (no
/// CRC_EXTRA): they are counted and skipped by their len once the byte after them is seen
/// to start the next frame and no good frame starts inside them; otherwise their start
/// byte is taken for garbage.
class Parser {
 public:
  /// Consumes n bytes; returns the frames completed by them, in stream order.
  std::vector<Frame> feed(const uint8_t* data, std::size_t n);
  const ParserStats& stats() const { return stats_; }
  /// Bytes held of an incomplete frame.
  std::size_t pending() const { return size_; }
  void reset();

 private:
  void process(std::vector<Frame>& out);
  /// Skips an unverifiable frame of `total` bytes (counting it) or its start byte; false
  /// when the byte after it has not arrived yet.
  bool skipUnverified(std::size_t total, uint64_t* counter);
  /// A complete known-id v2 frame with a good CRC starts at buf_[i].
  bool validFrameAt(std::size_t i) const;
  void drop(std::size_t n);

  std::array<uint8_t, kMaxFrameLen + 1> buf_{};  // a frame and the byte after it
  std::size_t size_{0};
  ParserStats stats_{};
};

/// Typed views of a frame: nullopt if frame.msgid is another message.
std::optional<Heartbeat> decodeHeartbeat(const Frame& f);
std::optional<Attitude> decodeAttitude(const Frame& f);
std::optional<LocalPositionNed> decodeLocalPositionNed(const Frame& f);
std::optional<CommandLong> decodeCommandLong(const Frame& f);
std::optional<CommandAck> decodeCommandAck(const Frame& f);
std::optional<SetPositionTargetLocalNed> decodeSetPositionTargetLocalNed(const Frame& f);

}  // namespace tcmpc::mavlink
