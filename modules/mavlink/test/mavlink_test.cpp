// MAVLink v2 codec: the reference's known frames byte-exact, seeded random round trips,
// and the stream parser under splits, garbage, corruption, v1 and signed frames, fuzz.
#include "tcmpc/mavlink/mavlink.h"
#include "tcmpc/mavlink/udp.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

namespace tcmpc::mavlink {
namespace {

using Bytes = std::vector<uint8_t>;

// "fd 09 00" -> bytes.
Bytes hex(const std::string& s) {
  Bytes out;
  std::istringstream is(s);
  std::string tok;
  while (is >> tok) out.push_back(static_cast<uint8_t>(std::stoul(tok, nullptr, 16)));
  return out;
}
Bytes zeros(std::size_t n) { return Bytes(n, 0); }
Bytes cat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

// Field-by-field equality, independent of pack/unpack.
auto tie(const Heartbeat& m) {
  return std::tie(m.custom_mode, m.type, m.autopilot, m.base_mode, m.system_status,
                  m.mavlink_version);
}
auto tie(const Attitude& m) {
  return std::tie(m.time_boot_ms, m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed);
}
auto tie(const LocalPositionNed& m) {
  return std::tie(m.time_boot_ms, m.x, m.y, m.z, m.vx, m.vy, m.vz);
}
auto tie(const CommandLong& m) {
  return std::tie(m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7, m.command,
                  m.target_system, m.target_component, m.confirmation);
}
auto tie(const CommandAck& m) {
  return std::tie(m.command, m.result, m.progress, m.result_param2, m.target_system,
                  m.target_component);
}
auto tie(const SetPositionTargetLocalNed& m) {
  return std::tie(m.time_boot_ms, m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw,
                  m.yaw_rate, m.type_mask, m.target_system, m.target_component, m.coordinate_frame);
}

std::optional<Heartbeat> decode(const Frame& f, const Heartbeat*) { return decodeHeartbeat(f); }
std::optional<Attitude> decode(const Frame& f, const Attitude*) { return decodeAttitude(f); }
std::optional<LocalPositionNed> decode(const Frame& f, const LocalPositionNed*) {
  return decodeLocalPositionNed(f);
}
std::optional<CommandLong> decode(const Frame& f, const CommandLong*) {
  return decodeCommandLong(f);
}
std::optional<CommandAck> decode(const Frame& f, const CommandAck*) { return decodeCommandAck(f); }
std::optional<SetPositionTargetLocalNed> decode(const Frame& f, const SetPositionTargetLocalNed*) {
  return decodeSetPositionTargetLocalNed(f);
}

std::vector<Frame> parseAll(const Bytes& b, Parser& p) { return p.feed(b.data(), b.size()); }
std::vector<Frame> parseAll(const Bytes& b) {
  Parser p;
  return parseAll(b, p);
}

// The reference's four known frames and their field values.
Heartbeat gcsHeartbeat() {
  Heartbeat m;
  m.type = 6;
  m.autopilot = 8;
  m.mavlink_version = 3;
  return m;
}
const Bytes kGcsHeartbeat = hex("fd 09 00 00 03 ff 00 00 00 00 00 00 00 00 06 08 00 00 03 c5 a5");

Heartbeat vehicleHeartbeat() {
  Heartbeat m;
  m.custom_mode = 5;
  m.type = 2;
  m.autopilot = 3;
  m.base_mode = 0x59;
  m.system_status = 3;
  m.mavlink_version = 3;
  return m;
}
const Bytes kVehicleHeartbeat =
    hex("fd 09 00 00 ef 01 02 00 00 00 05 00 00 00 02 03 59 03 03 2e 73");

CommandLong commandLong() {
  CommandLong m;
  m.param1 = 115.0f;
  m.param2 = 5000.0f;
  m.command = 511;
  return m;
}
const Bytes kCommandLong = cat(
    {hex("fd 1e 00 00 00 00 32 4c 00 00 00 00 e6 42 00 40 9c 45"), zeros(20), hex("ff 01 bc c3")});

SetPositionTargetLocalNed bodyVelocity() {
  SetPositionTargetLocalNed m;
  m.coordinate_frame = 8;
  m.type_mask = 0x05C7;
  m.vx = 1.0f;
  m.vy = 0.5f;
  m.vz = -0.2f;
  m.yaw_rate = 0.1f;
  m.target_system = 1;
  m.target_component = 1;
  return m;
}
const Bytes kBodyVelocity = cat({hex("fd 35 00 00 00 ff be 54 00 00"), zeros(16),
                                 hex("00 00 80 3f 00 00 00 3f cd cc 4c be"), zeros(16),
                                 hex("cd cc cc 3d c7 05 01 01 08 10 60")});

Bytes allKnownFrames() {
  return cat({kGcsHeartbeat, kVehicleHeartbeat, kCommandLong, kBodyVelocity});
}

// Independent of the parser: CRC of the frame fields as they would sit on the wire.
bool frameCrcHolds(const Frame& f) {
  const MessageInfo* info = messageInfo(f.msgid);
  if (info == nullptr) return false;
  Bytes b = {f.wire_len,
             f.incompat,
             f.compat,
             f.seq,
             f.sysid,
             f.compid,
             static_cast<uint8_t>(f.msgid),
             static_cast<uint8_t>(f.msgid >> 8),
             static_cast<uint8_t>(f.msgid >> 16)};
  b.insert(b.end(), f.payload.begin(), f.payload.begin() + f.wire_len);
  return crcAccumulate(info->crc_extra, crc16(b.data(), b.size())) == f.checksum;
}

TEST(Crc, Mcrf4xxCheckValue) {
  // The catalogued check value of CRC-16/MCRF4XX for "123456789".
  const std::string s = "123456789";
  EXPECT_EQ(crc16(reinterpret_cast<const uint8_t*>(s.data()), s.size()), 0x6F91);
}

TEST(MessageTable, LengthsAndCrcExtra) {
  const std::vector<std::tuple<uint32_t, int, int, int>> expected = {
      {0, 9, 9, 50},     {30, 28, 28, 39}, {32, 28, 28, 185},
      {76, 33, 33, 152}, {77, 10, 3, 143}, {84, 53, 53, 143}};
  for (const auto& [id, len, min_len, extra] : expected) {
    const MessageInfo* info = messageInfo(id);
    ASSERT_NE(info, nullptr) << id;
    EXPECT_EQ(info->len, len) << id;
    EXPECT_EQ(info->min_len, min_len) << id;
    EXPECT_EQ(info->crc_extra, extra) << id;
  }
  EXPECT_EQ(messageInfo(1), nullptr);
}

TEST(Encode, KnownFramesByteExact) {
  EXPECT_EQ(encode(gcsHeartbeat(), 3, 255, 0), kGcsHeartbeat);
  EXPECT_EQ(encode(vehicleHeartbeat(), 239, 1, 2), kVehicleHeartbeat);
  EXPECT_EQ(encode(commandLong(), 0, 0, 50), kCommandLong);
  EXPECT_EQ(encode(bodyVelocity(), 0, 255, 190), kBodyVelocity);
}

TEST(Encode, FixedBufferMatchesVector) {
  std::array<uint8_t, kMaxFrameLen> buf{};
  const std::size_t n = encode(bodyVelocity(), 0, 255, 190, buf);
  EXPECT_EQ(Bytes(buf.begin(), buf.begin() + n), kBodyVelocity);
}

TEST(Encode, AllZeroHeartbeatKeepsOneByte) {
  Heartbeat m;
  m.mavlink_version = 0;
  const Bytes f = encode(m, 7, 1, 1);
  ASSERT_EQ(f.size(), kHeaderLen + 1 + kCrcLen);
  EXPECT_EQ(f[1], 1);
  EXPECT_EQ(f[kHeaderLen], 0);
  const auto frames = parseAll(f);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].wire_len, 1);
  EXPECT_EQ(frames[0].payload_len, 9u);
  const auto d = decodeHeartbeat(frames[0]);
  ASSERT_TRUE(d);
  EXPECT_EQ(tie(*d), tie(m));
}

TEST(Encode, FieldOffsets) {
  Attitude a;
  a.yawspeed = 1.0f;  // f32 @24
  a.time_boot_ms = 0x04030201;
  std::array<uint8_t, kMaxPayloadLen> p{};
  pack(a, p.data());
  EXPECT_EQ(Bytes(p.begin(), p.begin() + 4), hex("01 02 03 04"));
  EXPECT_EQ(Bytes(p.begin() + 24, p.begin() + 28), hex("00 00 80 3f"));
  LocalPositionNed l;
  l.z = -0.2f;  // f32 @12
  p.fill(0);
  pack(l, p.data());
  EXPECT_EQ(Bytes(p.begin() + 12, p.begin() + 16), hex("cd cc 4c be"));
  CommandAck k;
  k.command = 0x0190;
  k.result = 4;
  k.progress = 5;
  k.result_param2 = -2;
  k.target_system = 6;
  k.target_component = 7;
  p.fill(0);
  pack(k, p.data());
  EXPECT_EQ(Bytes(p.begin(), p.begin() + 10), hex("90 01 04 05 fe ff ff ff 06 07"));
}

TEST(Decode, KnownFramesGiveTheirFields) {
  const auto frames = parseAll(allKnownFrames());
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[0].seq, 3);
  EXPECT_EQ(frames[0].sysid, 255);
  EXPECT_EQ(frames[0].compid, 0);
  EXPECT_EQ(tie(*decodeHeartbeat(frames[0])), tie(gcsHeartbeat()));
  EXPECT_EQ(frames[1].seq, 239);
  EXPECT_EQ(frames[1].sysid, 1);
  EXPECT_EQ(frames[1].compid, 2);
  EXPECT_EQ(tie(*decodeHeartbeat(frames[1])), tie(vehicleHeartbeat()));
  EXPECT_EQ(vehicleHeartbeat().custom_mode, 5u);

  // Truncated COMMAND_LONG: 30 bytes on the wire, zero-filled to 33.
  const Frame& cl = frames[2];
  EXPECT_EQ(cl.msgid, 76u);
  EXPECT_EQ(cl.compid, 50);
  EXPECT_EQ(cl.wire_len, 30);
  EXPECT_EQ(cl.payload_len, 33u);
  EXPECT_EQ(cl.payload[30], 0);
  EXPECT_EQ(cl.payload[31], 0);
  EXPECT_EQ(cl.payload[32], 0);
  EXPECT_FALSE(decodeHeartbeat(cl));
  const auto c = decodeCommandLong(cl);
  ASSERT_TRUE(c);
  EXPECT_EQ(tie(*c), tie(commandLong()));

  const auto s = decodeSetPositionTargetLocalNed(frames[3]);
  ASSERT_TRUE(s);
  EXPECT_EQ(frames[3].sysid, 255);
  EXPECT_EQ(frames[3].compid, 190);
  EXPECT_EQ(tie(*s), tie(bodyVelocity()));
  EXPECT_EQ(s->type_mask, 0x05C7);
  EXPECT_EQ(s->coordinate_frame, 8);
}

TEST(Decode, CommandAckWithoutExtensions) {
  // An older sender (or one whose extensions are zero) puts only the 3 base bytes.
  CommandAck k;
  k.command = 400;
  k.result = 0x02;
  const Bytes f = encode(k, 1, 1, 1);
  EXPECT_EQ(f[1], 3);
  const auto frames = parseAll(f);
  ASSERT_EQ(frames.size(), 1u);
  const auto d = decodeCommandAck(frames[0]);
  ASSERT_TRUE(d);
  EXPECT_EQ(tie(*d), tie(k));
}

// Random field values; each field is zero with probability 0.3 so that stripped trailing
// zeros (and zeros inside the payload) are common.
struct Rand {
  std::mt19937& rng;
  bool zero() { return std::bernoulli_distribution(0.3)(rng); }
  uint8_t u8() { return zero() ? 0 : static_cast<uint8_t>(rng()); }
  uint16_t u16() { return zero() ? 0 : static_cast<uint16_t>(rng()); }
  uint32_t u32() { return zero() ? 0 : static_cast<uint32_t>(rng()); }
  int32_t i32() { return zero() ? 0 : static_cast<int32_t>(rng()); }
  float f32() { return zero() ? 0.0f : std::uniform_real_distribution<float>(-1e4f, 1e4f)(rng); }
};

void randomize(Rand& r, Heartbeat& m) { m = {r.u32(), r.u8(), r.u8(), r.u8(), r.u8(), r.u8()}; }
void randomize(Rand& r, Attitude& m) {
  m = {r.u32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32()};
}
void randomize(Rand& r, LocalPositionNed& m) {
  m = {r.u32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32()};
}
void randomize(Rand& r, CommandLong& m) {
  m = {r.f32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32(),
       r.f32(), r.u16(), r.u8(),  r.u8(),  r.u8()};
}
void randomize(Rand& r, CommandAck& m) { m = {r.u16(), r.u8(), r.u8(), r.i32(), r.u8(), r.u8()}; }
void randomize(Rand& r, SetPositionTargetLocalNed& m) {
  m = {r.u32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32(), r.f32(),
       r.f32(), r.f32(), r.f32(), r.f32(), r.u16(), r.u8(),  r.u8(),  r.u8()};
}

template <class Msg>
void roundTrip(std::mt19937& rng, int n) {
  Rand r{rng};
  const MessageInfo* info = messageInfo(Msg::kId);
  ASSERT_NE(info, nullptr);
  Parser parser;
  for (int i = 0; i < n; ++i) {
    Msg m;
    randomize(r, m);
    const auto seq = static_cast<uint8_t>(rng());
    const auto sys = static_cast<uint8_t>(rng());
    const auto comp = static_cast<uint8_t>(rng());
    const Bytes f = encode(m, seq, sys, comp);
    // Expected wire length: full payload minus its trailing zeros, at least 1.
    std::array<uint8_t, kMaxPayloadLen> p{};
    pack(m, p.data());
    std::size_t len = info->len;
    while (len > 1 && p[len - 1] == 0) --len;
    ASSERT_EQ(f.size(), kHeaderLen + len + kCrcLen);
    ASSERT_EQ(f[1], len);
    const auto frames = parseAll(f, parser);
    ASSERT_EQ(frames.size(), 1u) << "message " << i;
    EXPECT_EQ(frames[0].msgid, Msg::kId);
    EXPECT_EQ(frames[0].seq, seq);
    EXPECT_EQ(frames[0].sysid, sys);
    EXPECT_EQ(frames[0].compid, comp);
    EXPECT_EQ(frames[0].payload_len, info->len);
    const auto d = decode(frames[0], static_cast<const Msg*>(nullptr));
    ASSERT_TRUE(d);
    EXPECT_TRUE(tie(*d) == tie(m)) << "message " << i;
  }
  EXPECT_EQ(parser.stats().frames_ok, static_cast<uint64_t>(n));
  EXPECT_EQ(parser.stats().crc_errors, 0u);
  EXPECT_EQ(parser.stats().bytes_discarded, 0u);
}

TEST(RoundTrip, EveryMessageWithRandomFields) {
  std::mt19937 rng(11);
  roundTrip<Heartbeat>(rng, 500);
  roundTrip<Attitude>(rng, 500);
  roundTrip<LocalPositionNed>(rng, 500);
  roundTrip<CommandLong>(rng, 500);
  roundTrip<CommandAck>(rng, 500);
  roundTrip<SetPositionTargetLocalNed>(rng, 500);
}

TEST(Parser, FrameSplitAtEveryByte) {
  const Bytes stream = allKnownFrames();
  for (std::size_t k = 0; k <= stream.size(); ++k) {
    Parser p;
    auto a = p.feed(stream.data(), k);
    const auto b = p.feed(stream.data() + k, stream.size() - k);
    a.insert(a.end(), b.begin(), b.end());
    ASSERT_EQ(a.size(), 4u) << "split at " << k;
    EXPECT_EQ(tie(*decodeHeartbeat(a[0])), tie(gcsHeartbeat()));
    EXPECT_EQ(tie(*decodeCommandLong(a[2])), tie(commandLong()));
    EXPECT_EQ(tie(*decodeSetPositionTargetLocalNed(a[3])), tie(bodyVelocity()));
    EXPECT_EQ(p.stats().frames_ok, 4u);
    EXPECT_EQ(p.stats().bytes_discarded, 0u);
    EXPECT_EQ(p.pending(), 0u);
  }
}

TEST(Parser, ByteAtATime) {
  const Bytes stream = allKnownFrames();
  Parser p;
  std::size_t n = 0;
  for (uint8_t b : stream) n += p.feed(&b, 1).size();
  EXPECT_EQ(n, 4u);
}

TEST(Parser, GarbageBetweenFramesIsDiscardedAndCounted) {
  std::mt19937 rng(3);
  auto garbage = [&](std::size_t n) {
    Bytes g;
    while (g.size() < n) {
      const auto b = static_cast<uint8_t>(rng());
      if (b != kStxV2 && b != kStxV1) g.push_back(b);
    }
    return g;
  };
  const Bytes g1 = garbage(17), g2 = garbage(1), g3 = garbage(40), g4 = garbage(5);
  const Bytes stream =
      cat({g1, kGcsHeartbeat, g2, kCommandLong, g3, kBodyVelocity, kVehicleHeartbeat, g4});
  Parser p;
  const auto frames = parseAll(stream, p);
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[0].msgid, 0u);
  EXPECT_EQ(frames[1].msgid, 76u);
  EXPECT_EQ(frames[2].msgid, 84u);
  EXPECT_EQ(frames[3].msgid, 0u);
  EXPECT_EQ(p.stats().bytes_discarded, g1.size() + g2.size() + g3.size() + g4.size());
  EXPECT_EQ(p.stats().crc_errors, 0u);
}

TEST(Parser, CorruptByteGivesCrcErrorAndNextFrameDecodes) {
  // Corrupt each byte of the first frame in turn. Whatever the byte (start, len, header,
  // payload, CRC), the frame is not reported and the one behind it is. Trailing zero bytes
  // stand for later traffic, completing a frame whose len was corrupted upwards.
  const Bytes a = kCommandLong;
  for (std::size_t i = 0; i < a.size(); ++i) {
    Bytes bad = a;
    bad[i] ^= 0x55;
    Parser p;
    const auto frames = parseAll(cat({bad, kBodyVelocity, zeros(300)}), p);
    ASSERT_EQ(frames.size(), 1u) << "byte " << i;
    EXPECT_EQ(tie(*decodeSetPositionTargetLocalNed(frames[0])), tie(bodyVelocity()));
    if (i >= kHeaderLen || i == 1) {
      EXPECT_EQ(p.stats().crc_errors, 1u) << "byte " << i;
    }
  }
}

TEST(Parser, V1FrameIsSkippedAndCounted) {
  // v1: FE len seq sys comp msgid payload crc. Its CRC is not checked; it is only skipped.
  const Bytes v1 = cat({hex("fe 09 00 01 01 00"), hex("00 00 00 00 06 08 00 00 03"), hex("12 34")});
  Parser p;
  const auto frames = parseAll(cat({v1, kGcsHeartbeat, v1, kVehicleHeartbeat}), p);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(p.stats().v1_frames, 2u);
  EXPECT_EQ(p.stats().bytes_discarded, 0u);
}

TEST(Parser, SignedFrameSkipsSignature) {
  Bytes s = kGcsHeartbeat;
  s[2] = kIncompatSigned;  // incompat is covered by the CRC: recompute it
  const uint16_t crc = crcAccumulate(50, crc16(s.data() + 1, kHeaderLen - 1 + 9));
  s[kHeaderLen + 9] = static_cast<uint8_t>(crc);
  s[kHeaderLen + 10] = static_cast<uint8_t>(crc >> 8);
  // 13 signature bytes, with start bytes among them to show they are not scanned.
  const Bytes sig = hex("01 fd fe 03 04 05 06 07 08 09 0a 0b fd");
  Parser p;
  const auto frames = parseAll(cat({s, sig, kVehicleHeartbeat}), p);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].incompat, kIncompatSigned);
  EXPECT_EQ(tie(*decodeHeartbeat(frames[0])), tie(gcsHeartbeat()));
  EXPECT_EQ(tie(*decodeHeartbeat(frames[1])), tie(vehicleHeartbeat()));
  EXPECT_EQ(p.stats().signed_frames, 1u);
  EXPECT_EQ(p.stats().signature_bytes, 13u);
  EXPECT_EQ(p.stats().bytes_discarded, 0u);
}

TEST(Parser, UnknownIncompatFlagIsDropped) {
  // incompat 0x02 is not defined: the frame cannot be read, parsing resumes after its start.
  Bytes f = kGcsHeartbeat;
  f[2] = 0x02;
  Parser p;
  const auto frames = parseAll(cat({f, kVehicleHeartbeat}), p);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(tie(*decodeHeartbeat(frames[0])), tie(vehicleHeartbeat()));
  EXPECT_EQ(p.stats().bad_incompat, 1u);
  EXPECT_EQ(p.stats().bytes_discarded, f.size() - 1);
}

TEST(Parser, AStrayStartByteInGarbageDoesNotSwallowTheFramesBehindIt) {
  // 0xFE then a v2 frame: read as v1, its "len" would be 0xFD = 253 bytes, covering the
  // heartbeats behind it. Likewise 0xFD with an unknown id. (Until the bytes its len
  // claims have arrived, the parser cannot tell, so the frames wait for them.)
  for (const Bytes& junk : {hex("11 fe"), hex("22 fd 30 00 00 05 01 01 99 99 99")}) {
    Bytes stream = junk;
    for (int i = 0; i < 15; ++i) stream = cat({stream, i % 2 ? kVehicleHeartbeat : kGcsHeartbeat});
    Parser p;
    const auto frames = parseAll(stream, p);
    EXPECT_EQ(frames.size(), 15u);
    EXPECT_EQ(p.stats().v1_frames + p.stats().unknown_ids, 0u);
  }
}

TEST(Parser, UnknownIdIsSkippedAndCounted) {
  const Bytes unknown = cat({hex("fd 04 00 00 09 01 01 56 34 12 aa bb cc dd 00 00")});
  Parser p;
  const auto frames = parseAll(cat({unknown, kCommandLong}), p);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].msgid, 76u);
  EXPECT_EQ(p.stats().unknown_ids, 1u);
}

TEST(Parser, LenLongerThanMessageDoesNotOverrun) {
  // A HEARTBEAT (len 9) sent with len 255 and a valid CRC: accepted, the extra bytes kept
  // in the frame but ignored by the typed decode.
  std::mt19937 rng(5);
  Bytes f = cat({hex("fd ff 00 00 01 02 03 00 00 00")});
  for (int i = 0; i < 255; ++i) f.push_back(static_cast<uint8_t>(rng()));
  const uint16_t crc = crcAccumulate(50, crc16(f.data() + 1, kHeaderLen - 1 + 255));
  f.push_back(static_cast<uint8_t>(crc));
  f.push_back(static_cast<uint8_t>(crc >> 8));
  Parser p;
  const auto frames = parseAll(cat({f, kGcsHeartbeat}), p);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].wire_len, 255);
  EXPECT_EQ(frames[0].payload_len, 255u);
  const auto d = decodeHeartbeat(frames[0]);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->custom_mode, static_cast<uint32_t>(f[10] | f[11] << 8 | f[12] << 16 |
                                                  static_cast<uint32_t>(f[13]) << 24));
}

TEST(Parser, FuzzedStreamNeverReportsABadFrame) {
  std::mt19937 rng(2024);
  Rand r{rng};
  Bytes stream;
  std::size_t clean_frames = 0;
  while (stream.size() < 200000) {
    const int kind = std::uniform_int_distribution<int>(0, 3)(rng);
    if (kind == 0) {  // random bytes, start bytes included
      const int n = std::uniform_int_distribution<int>(1, 64)(rng);
      for (int i = 0; i < n; ++i) stream.push_back(static_cast<uint8_t>(rng()));
      continue;
    }
    Bytes f;
    switch (std::uniform_int_distribution<int>(0, 5)(rng)) {
      case 0: {
        Heartbeat m;
        randomize(r, m);
        f = encode(m, 1, 1, 1);
        break;
      }
      case 1: {
        Attitude m;
        randomize(r, m);
        f = encode(m, 2, 1, 1);
        break;
      }
      case 2: {
        LocalPositionNed m;
        randomize(r, m);
        f = encode(m, 3, 1, 1);
        break;
      }
      case 3: {
        CommandLong m;
        randomize(r, m);
        f = encode(m, 4, 1, 1);
        break;
      }
      case 4: {
        CommandAck m;
        randomize(r, m);
        f = encode(m, 5, 1, 1);
        break;
      }
      default: {
        SetPositionTargetLocalNed m;
        randomize(r, m);
        f = encode(m, 6, 1, 1);
      }
    }
    if (kind == 1) {  // one corrupted byte
      const auto i = std::uniform_int_distribution<std::size_t>(0, f.size() - 1)(rng);
      f[i] ^= static_cast<uint8_t>(1 + rng() % 255);
    } else {
      ++clean_frames;
    }
    stream.insert(stream.end(), f.begin(), f.end());
  }
  Parser p;
  std::size_t reported = 0;
  for (std::size_t pos = 0; pos < stream.size();) {
    const std::size_t n =
        std::min(stream.size() - pos, std::uniform_int_distribution<std::size_t>(1, 300)(rng));
    for (const Frame& f : p.feed(stream.data() + pos, n)) {
      ++reported;
      EXPECT_TRUE(frameCrcHolds(f));
      EXPECT_LE(f.wire_len, f.payload_len);
    }
    pos += n;
    ASSERT_LE(p.pending(), kMaxFrameLen);
  }
  EXPECT_EQ(reported, p.stats().frames_ok);
  // A random 0xFE or 0xFD with an unknown id is not skipped by its len unless a frame
  // follows it, so garbage hides almost no clean frame (a corrupted frame's neighbours
  // can still go: a flipped len byte of a known id spans them).
  EXPECT_GT(reported, clean_frames * 97 / 100);
  EXPECT_GT(p.stats().crc_errors, 0u);
  EXPECT_GT(p.stats().bytes_discarded, 0u);

  // Pure noise.
  Parser q;
  Bytes noise(100000);
  for (auto& b : noise) b = static_cast<uint8_t>(rng());
  for (const Frame& f : q.feed(noise.data(), noise.size())) EXPECT_TRUE(frameCrcHolds(f));
}

// GIVEN an IPv6 literal (the link is IPv4), THEN a bad address saying so, not a name
// that "does not resolve"; an IPv4 address still parses.
TEST(UdpUrl, AnIpv6AddressIsRefusedAsUnsupported) {
  for (const std::string url : {"udp://[::1]:14580", "udp://::1:14580", "udp://fe80::1:14540"}) {
    try {
      parseUdpUrl(url);
      ADD_FAILURE() << "accepted " << url;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(
                    "is an IPv6 address: IPv6 addresses are not supported; use an IPv4 address "
                    "or host name"),
                std::string::npos)
          << e.what();
    }
  }
  EXPECT_EQ(parseUdpUrl("udp://127.0.0.1:14580").port, 14580);
}

}  // namespace
}  // namespace tcmpc::mavlink
