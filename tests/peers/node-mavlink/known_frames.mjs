#!/usr/bin/env node
// Self-test of the decoding path (mav.mjs over node-mavlink) on the known frames of the
// MAVLink reference, before any of our traffic is judged with it: node-mavlink's CRC_EXTRA
// table, its field offsets, zero-filling of truncated payloads, and that a bad CRC is counted.
// Exit 0 when all hold, 1 otherwise.
import { splitDatagram, decodePacket, MSG_ID_MAGIC_NUMBER } from './mav.mjs';

let failures = 0;
function expect(what, got, want) {
  const ok = JSON.stringify(got) === JSON.stringify(want);
  if (!ok) failures++;
  process.stdout.write(`${ok ? 'PASS' : 'FAIL'} ${what}${ok ? '' : `: got ${JSON.stringify(got)}, want ${JSON.stringify(want)}`}\n`);
}
const hex = (s) => Buffer.from(s.replace(/\s+/g, ''), 'hex');

// CRC_EXTRA (the reference's table) as node-mavlink's registry has it
const extra = { 0: 50, 30: 39, 32: 185, 76: 152, 77: 143, 84: 143 };
for (const [id, v] of Object.entries(extra)) expect(`CRC_EXTRA of msgid ${id}`, MSG_ID_MAGIC_NUMBER[id], v);

function one(buf) {
  const r = splitDatagram(buf);
  if (r.packets.length !== 1) return { ...r, rec: null };
  return { ...r, rec: decodePacket(r.packets[0]) };
}

{
  const r = one(hex('fd 09 00 00 03 ff 00 00 00 00 00 00 00 00 06 08 00 00 03 c5 a5'));
  expect('HEARTBEAT seq 3 from 255/0', r.rec && [r.rec.seq, r.rec.sysid, r.rec.compid, r.rec.fields],
    [3, 255, 0, { custom_mode: 0, type: 6, autopilot: 8, base_mode: 0, system_status: 0, mavlink_version: 3 }]);
}
{
  const r = one(hex('fd 09 00 00 ef 01 02 00 00 00 05 00 00 00 02 03 59 03 03 2e 73'));
  expect('HEARTBEAT seq 239 from 1/2', r.rec && [r.rec.seq, r.rec.sysid, r.rec.compid, r.rec.fields],
    [239, 1, 2, { custom_mode: 5, type: 2, autopilot: 3, base_mode: 0x59, system_status: 3, mavlink_version: 3 }]);
}
{
  const r = one(hex('fd 1e 00 00 00 00 32 4c 00 00 00 00 e6 42 00 40 9c 45' + ' 00'.repeat(20) + ' ff 01 bc c3'));
  const f = r.rec && r.rec.fields;
  expect('COMMAND_LONG truncated to 30 bytes (zero-filled)', f && [r.rec.len, r.rec.expected_len, f.param1, f.param2, f.command, f.target_system, f.confirmation],
    [30, 30, 115, 5000, 511, 0, 0]);
}
const setpoint = hex('fd 35 00 00 00 ff be 54 00 00' + ' 00'.repeat(16) + ' 00 00 80 3f 00 00 00 3f cd cc 4c be' +
  ' 00'.repeat(16) + ' cd cc cc 3d c7 05 01 01 08 10 60');
{
  const r = one(setpoint);
  const f = r.rec && r.rec.fields;
  expect('SET_POSITION_TARGET_LOCAL_NED body-frame velocity',
    f && [r.rec.sysid, r.rec.compid, f.coordinate_frame, f.type_mask, f.vx, f.vy, f.vz, f.yaw_rate, f.target_system, f.target_component, f.x, f.afz, f.yaw],
    [255, 190, 8, 0x05c7, 1, 0.5, Math.fround(-0.2), Math.fround(0.1), 1, 1, 0, 0, 0]);
}
{
  const bad = Buffer.from(setpoint);
  bad[bad.length - 1] ^= 0x01;
  const r = splitDatagram(bad);
  expect('a flipped CRC bit: no packet, counted as invalid and onCrcError', [r.packets.length, r.invalid >= 1, r.crcErrors >= 1], [0, true, true]);
}
{
  const bad = Buffer.from(setpoint);
  bad[30] ^= 0x40; // a payload bit (vx)
  const r = splitDatagram(bad);
  expect('a flipped payload bit: no packet, counted', [r.packets.length, r.invalid >= 1], [0, true]);
}
{
  const r = splitDatagram(Buffer.concat([setpoint, setpoint]));
  expect('two frames in one datagram', [r.packets.length, r.leftover], [2, 0]);
}
{
  const r = splitDatagram(setpoint.subarray(0, 40));
  expect('a cut frame: no packet, leftover bytes', [r.packets.length, r.leftover > 0], [0, true]);
}

process.stdout.write(failures === 0 ? 'known frames: PASS\n' : `known frames: FAIL (${failures})\n`);
process.exit(failures === 0 ? 0 : 1);
