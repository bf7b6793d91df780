// The decoding shared by peer.mjs and known_frames.mjs: node-mavlink (npm, by padcom, with
// the message tables of mavlink-mappings) splits, CRC-checks, parses and deserializes; this
// file only drives it one UDP datagram at a time and turns its objects into plain JSON.
//
// How node-mavlink treats a bad CRC (node-mavlink 2.3.0, lib/mavlink.js): its
// MavLinkPacketSplitter looks the msgid up in MSG_ID_MAGIC_NUMBER (the CRC_EXTRA of every
// message of every dialect it ships), recomputes the X.25 CRC over header bytes 1..9 and the
// payload plus CRC_EXTRA, and on a mismatch does NOT emit the packet: it counts it in
// `invalidPackages`, calls the `onCrcError(buffer)` option, emits a 'warn' log event (on its
// Logger's event emitter, nothing is printed), drops ONE byte (the STX) and rescans the rest for
// another 0xFD. A msgid without a CRC_EXTRA is dropped whole and counted in
// `unknownPackagesCount`. The splitter keeps unconsumed bytes for the next chunk, which suits a
// serial byte stream; over UDP we give every datagram a fresh splitter so that the remains of
// a corrupt datagram can never swallow or corrupt the next one, and we report its counters.
import mavlink from 'node-mavlink';

export const {
  MavLinkPacketSplitter,
  MavLinkPacketParser,
  MavLinkProtocolV2,
  minimal,
  common,
  MSG_ID_MAGIC_NUMBER,
} = mavlink;

// Message classes by id: minimal (HEARTBEAT) and common (everything PX4 offboard uses).
export const REGISTRY = { ...common.REGISTRY, ...minimal.REGISTRY };

// Fields keyed by their MAVLink names (time_boot_ms, type_mask, ...), not node-mavlink's
// camelCase; 64-bit integers (BigInt) as numbers when exact, else as strings.
export function plainFields(data, clazz) {
  const out = {};
  for (const f of clazz.FIELDS) {
    let v = data[f.name];
    if (typeof v === 'bigint') v = v <= BigInt(Number.MAX_SAFE_INTEGER) ? Number(v) : v.toString();
    out[f.source] = v;
  }
  return out;
}

// Runs one datagram through a fresh MavLinkPacketSplitter and MavLinkPacketParser.
// Returns the parsed packets and what the splitter counted.
export function splitDatagram(buf) {
  const frames = [];
  let crcErrors = 0;
  const splitter = new MavLinkPacketSplitter({}, { onCrcError: () => { crcErrors++; } });
  // Drive the Transform synchronously: _transform is the stream's own implementation hook;
  // push() is where it hands each complete, CRC-valid frame on.
  splitter.push = (chunk) => {
    if (chunk !== null) frames.push(chunk);
    return true;
  };
  let error = null;
  splitter._transform(buf, 'buffer', (err) => { if (err) error = err; });
  if (error) throw error;
  const parser = new MavLinkPacketParser();
  const packets = [];
  for (const frame of frames) {
    parser._transform(frame, 'buffer', (err, packet) => {
      if (err) throw err;
      packets.push(packet);
    });
  }
  const leadingJunk = buf.length > 0 && buf[0] !== 0xfd && buf[0] !== 0xfe;
  return {
    packets,
    valid: splitter.validPackages,
    invalid: splitter.invalidPackages, // bad CRC (each resync attempt inside a bad frame too)
    crcErrors, // onCrcError calls: the same events as `invalid`
    unknown: splitter.unknownPackagesCount,
    leftover: splitter.buffer.length, // bytes of an incomplete frame at the datagram's end
    leadingJunk,
  };
}

// The payload length a MAVLink 2 sender must put on the wire: the message's full length with
// trailing zero bytes removed, at least one byte kept.
export function truncatedLength(payload, fullLength) {
  let n = fullLength;
  while (n > 1 && payload[n - 1] === 0) n--;
  return n;
}

// Decodes one parsed packet into a plain record (header, fields) or null fields when no class.
export function decodePacket(packet) {
  const h = packet.header;
  const clazz = REGISTRY[h.msgid];
  const rec = {
    magic: h.magic,
    len: h.payloadLength,
    incompat: h.incompatibilityFlags,
    compat: h.compatibilityFlags,
    seq: h.seq,
    sysid: h.sysid,
    compid: h.compid,
    msgid: h.msgid,
    name: clazz ? clazz.MSG_NAME : null,
    signed: packet.signature !== null,
    fields: null,
    expected_len: null,
  };
  if (clazz) {
    rec.fields = plainFields(packet.protocol.data(packet.payload, clazz), clazz);
    rec.expected_len = truncatedLength(packet.payload, clazz.PAYLOAD_LENGTH);
  }
  return rec;
}

// Serializes a message as MAVLink 2 from sysid/compid with the given sequence number.
export function serialize(message, sysid, compid, seq) {
  return new MavLinkProtocolV2(sysid, compid).serialize(message, seq & 255);
}
