#include "tcmpc/mavlink/mavlink.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

namespace tcmpc::mavlink {
namespace {

// Ordered by id. len includes extension fields; min_len is the base message.
constexpr std::array<MessageInfo, 6> kMessages{{
    {Heartbeat::kId, 9, 9, 50},
    {Attitude::kId, 28, 28, 39},
    {LocalPositionNed::kId, 28, 28, 185},
    {CommandLong::kId, 33, 33, 152},
    {CommandAck::kId, 10, 3, 143},
    {SetPositionTargetLocalNed::kId, 53, 53, 143},
}};

// Little-endian field access, independent of the host's byte order.
void putU8(uint8_t* p, std::size_t off, uint8_t v) { p[off] = v; }
void putU16(uint8_t* p, std::size_t off, uint16_t v) {
  p[off] = static_cast<uint8_t>(v);
  p[off + 1] = static_cast<uint8_t>(v >> 8);
}
void putU32(uint8_t* p, std::size_t off, uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) p[off + i] = static_cast<uint8_t>(v >> (8 * i));
}
void putI32(uint8_t* p, std::size_t off, int32_t v) {
  uint32_t u = 0;
  std::memcpy(&u, &v, 4);
  putU32(p, off, u);
}
void putF32(uint8_t* p, std::size_t off, float v) {
  uint32_t u = 0;
  std::memcpy(&u, &v, 4);
  putU32(p, off, u);
}
uint8_t getU8(const uint8_t* p, std::size_t off) { return p[off]; }
uint16_t getU16(const uint8_t* p, std::size_t off) {
  return static_cast<uint16_t>(p[off] | (p[off + 1] << 8));
}
uint32_t getU32(const uint8_t* p, std::size_t off) {
  uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<uint32_t>(p[off + i]) << (8 * i);
  return v;
}
int32_t getI32(const uint8_t* p, std::size_t off) {
  const uint32_t u = getU32(p, off);
  int32_t v = 0;
  std::memcpy(&v, &u, 4);
  return v;
}
float getF32(const uint8_t* p, std::size_t off) {
  const uint32_t u = getU32(p, off);
  float v = 0;
  std::memcpy(&v, &u, 4);
  return v;
}

// CRC of header bytes 1..9 and payload, then CRC_EXTRA.
uint16_t frameCrc(const uint8_t* frame, std::size_t payload_len, uint8_t crc_extra) {
  uint16_t crc = crc16(frame + 1, kHeaderLen - 1 + payload_len);
  return crcAccumulate(crc_extra, crc);
}

// The field visitors of fields(): little-endian write and read at the field's offset.
struct Writer {
  uint8_t* p;
  void operator()(std::size_t off, uint8_t v) const { putU8(p, off, v); }
  void operator()(std::size_t off, uint16_t v) const { putU16(p, off, v); }
  void operator()(std::size_t off, uint32_t v) const { putU32(p, off, v); }
  void operator()(std::size_t off, int32_t v) const { putI32(p, off, v); }
  void operator()(std::size_t off, float v) const { putF32(p, off, v); }
};
struct Reader {
  const uint8_t* p;
  void operator()(std::size_t off, uint8_t& v) const { v = getU8(p, off); }
  void operator()(std::size_t off, uint16_t& v) const { v = getU16(p, off); }
  void operator()(std::size_t off, uint32_t& v) const { v = getU32(p, off); }
  void operator()(std::size_t off, int32_t& v) const { v = getI32(p, off); }
  void operator()(std::size_t off, float& v) const { v = getF32(p, off); }
};

template <class Msg>
void packFields(const Msg& m, uint8_t* out) {
  Msg::fields(m, Writer{out});
}

template <class Msg>
std::optional<Msg> decodeAs(const Frame& f) {
  if (f.msgid != Msg::kId) return std::nullopt;
  Msg m;
  Msg::fields(m, Reader{f.payload.data()});
  return m;
}

}  // namespace

uint16_t crcAccumulate(uint8_t byte, uint16_t crc) {
  uint8_t tmp = static_cast<uint8_t>(byte ^ static_cast<uint8_t>(crc & 0xFF));
  tmp = static_cast<uint8_t>(tmp ^ (tmp << 4));
  return static_cast<uint16_t>((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4));
}

uint16_t crc16(const uint8_t* data, std::size_t n, uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i) crc = crcAccumulate(data[i], crc);
  return crc;
}

const MessageInfo* messageInfo(uint32_t msgid) {
  for (const MessageInfo& m : kMessages) {
    if (m.id == msgid) return &m;
  }
  return nullptr;
}

void pack(const Heartbeat& m, uint8_t* out) { packFields(m, out); }
void pack(const Attitude& m, uint8_t* out) { packFields(m, out); }
void pack(const LocalPositionNed& m, uint8_t* out) { packFields(m, out); }
void pack(const CommandLong& m, uint8_t* out) { packFields(m, out); }
void pack(const CommandAck& m, uint8_t* out) { packFields(m, out); }
void pack(const SetPositionTargetLocalNed& m, uint8_t* out) { packFields(m, out); }

std::size_t encodeFrame(uint32_t msgid, const uint8_t* payload, uint8_t seq, uint8_t sysid,
                        uint8_t compid, std::array<uint8_t, kMaxFrameLen>& out) {
  const MessageInfo* info = messageInfo(msgid);
  if (info == nullptr) {
    throw std::invalid_argument("mavlink::encodeFrame: unknown msgid " + std::to_string(msgid));
  }
  std::size_t len = info->len;
  while (len > 1 && payload[len - 1] == 0) --len;  // v2 payload truncation
  out[0] = kStxV2;
  out[1] = static_cast<uint8_t>(len);
  out[2] = 0;  // incompat: unsigned
  out[3] = 0;  // compat
  out[4] = seq;
  out[5] = sysid;
  out[6] = compid;
  out[7] = static_cast<uint8_t>(msgid);
  out[8] = static_cast<uint8_t>(msgid >> 8);
  out[9] = static_cast<uint8_t>(msgid >> 16);
  std::copy(payload, payload + len, out.begin() + kHeaderLen);
  const uint16_t crc = frameCrc(out.data(), len, info->crc_extra);
  out[kHeaderLen + len] = static_cast<uint8_t>(crc);
  out[kHeaderLen + len + 1] = static_cast<uint8_t>(crc >> 8);
  return kHeaderLen + len + kCrcLen;
}

std::vector<Frame> Parser::feed(const uint8_t* data, std::size_t n) {
  std::vector<Frame> out;
  for (std::size_t i = 0; i < n; ++i) {
    // process() leaves at most one incomplete frame (and the byte after it), so this fits.
    buf_[size_++] = data[i];
    process(out);
  }
  return out;
}

void Parser::reset() {
  size_ = 0;
  stats_ = ParserStats{};
}

void Parser::drop(std::size_t n) {
  std::copy(buf_.begin() + n, buf_.begin() + size_, buf_.begin());
  size_ -= n;
}

bool Parser::validFrameAt(std::size_t i) const {
  if (buf_[i] != kStxV2 || i + kHeaderLen > size_) return false;
  const std::size_t len = buf_[i + 1];
  const uint8_t incompat = buf_[i + 2];
  if ((incompat & ~kIncompatSigned) != 0) return false;
  if (i + kHeaderLen + len + kCrcLen > size_) return false;  // not all here: cannot tell
  const uint32_t msgid = static_cast<uint32_t>(buf_[i + 7]) |
                         (static_cast<uint32_t>(buf_[i + 8]) << 8) |
                         (static_cast<uint32_t>(buf_[i + 9]) << 16);
  const MessageInfo* info = messageInfo(msgid);
  if (info == nullptr) return false;
  const std::size_t c = i + kHeaderLen + len;
  const uint16_t rx_crc = static_cast<uint16_t>(buf_[c] | (buf_[c + 1] << 8));
  return frameCrc(buf_.data() + i, len, info->crc_extra) == rx_crc;
}

bool Parser::skipUnverified(std::size_t total, uint64_t* counter) {
  // A frame without a CRC we can check (v1, or an id not in the table) is skipped by its
  // len only when the byte after it starts a frame, as in a clean stream, and no frame
  // whose CRC checks out starts inside it. Otherwise its start byte was garbage (a random
  // 0xFE or 0xFD): skipping a random len would swallow the good frames behind it, so only
  // that byte goes and the scan resumes.
  if (size_ < total + 1) return false;  // wait for the byte after it
  bool hides_frame = false;             // a good frame starts inside it: it was no frame
  for (std::size_t i = 1; i < total && !hides_frame; ++i) hides_frame = validFrameAt(i);
  if (!hides_frame && (buf_[total] == kStxV2 || buf_[total] == kStxV1)) {
    ++*counter;
    drop(total);
  } else {
    ++stats_.bytes_discarded;
    drop(1);
  }
  return true;
}

void Parser::process(std::vector<Frame>& out) {
  while (size_ > 0) {
    if (buf_[0] != kStxV2 && buf_[0] != kStxV1) {
      std::size_t skip = 1;
      while (skip < size_ && buf_[skip] != kStxV2 && buf_[skip] != kStxV1) ++skip;
      stats_.bytes_discarded += skip;
      drop(skip);
      continue;
    }
    if (size_ < 2) return;
    const std::size_t len = buf_[1];
    if (buf_[0] == kStxV1) {
      // STX len seq sys comp msgid payload crc[2]
      if (!skipUnverified(6 + len + kCrcLen, &stats_.v1_frames)) return;
      continue;
    }
    if (size_ < 3) return;
    const uint8_t incompat = buf_[2];
    if ((incompat & ~kIncompatSigned) != 0) {
      // A flag we do not understand: the frame cannot be parsed (MAVLink rule), and this
      // start byte is likely garbage. Resume at the next byte.
      ++stats_.bad_incompat;
      drop(1);
      continue;
    }
    const bool is_signed = (incompat & kIncompatSigned) != 0;
    const std::size_t total = kHeaderLen + len + kCrcLen + (is_signed ? kSignatureLen : 0);
    if (size_ < total) return;
    const uint32_t msgid = static_cast<uint32_t>(buf_[7]) | (static_cast<uint32_t>(buf_[8]) << 8) |
                           (static_cast<uint32_t>(buf_[9]) << 16);
    const MessageInfo* info = messageInfo(msgid);
    if (info == nullptr) {
      if (!skipUnverified(total, &stats_.unknown_ids)) return;
      continue;
    }
    const uint16_t rx_crc =
        static_cast<uint16_t>(buf_[kHeaderLen + len] | (buf_[kHeaderLen + len + 1] << 8));
    if (frameCrc(buf_.data(), len, info->crc_extra) != rx_crc) {
      ++stats_.crc_errors;
      drop(1);  // rescan: a corrupt len must not hide the frames behind this one
      continue;
    }
    Frame f;
    f.msgid = msgid;
    f.incompat = incompat;
    f.compat = buf_[3];
    f.seq = buf_[4];
    f.sysid = buf_[5];
    f.compid = buf_[6];
    f.wire_len = static_cast<uint8_t>(len);
    f.checksum = rx_crc;
    f.payload_len = std::max<std::size_t>(len, info->len);
    std::copy(buf_.begin() + kHeaderLen, buf_.begin() + kHeaderLen + len, f.payload.begin());
    if (is_signed) {
      ++stats_.signed_frames;
      stats_.signature_bytes += kSignatureLen;
    }
    ++stats_.frames_ok;
    out.push_back(f);
    drop(total);
  }
}

std::optional<Heartbeat> decodeHeartbeat(const Frame& f) { return decodeAs<Heartbeat>(f); }
std::optional<Attitude> decodeAttitude(const Frame& f) { return decodeAs<Attitude>(f); }
std::optional<LocalPositionNed> decodeLocalPositionNed(const Frame& f) {
  return decodeAs<LocalPositionNed>(f);
}
std::optional<CommandLong> decodeCommandLong(const Frame& f) { return decodeAs<CommandLong>(f); }
std::optional<CommandAck> decodeCommandAck(const Frame& f) { return decodeAs<CommandAck>(f); }
std::optional<SetPositionTargetLocalNed> decodeSetPositionTargetLocalNed(const Frame& f) {
  return decodeAs<SetPositionTargetLocalNed>(f);
}

}  // namespace tcmpc::mavlink
