#!/usr/bin/env node
// Checks what peer.mjs decoded (with node-mavlink) against the run's steps.csv and prints a
// PASS/FAIL line per criterion; exit 0 when all pass, 1 when any fails, 2 on a usage error.
//
//   node check.mjs --peer PEER.json --steps steps.csv [options]
//   node check.mjs --dir DIR [options]
//
// --dir DIR          judge every subdirectory of DIR that holds a peer.json against its
//                    steps.csv, in one process (the checker self-test's many cases): writes
//                    each one's check.txt (what --peer/--steps would print, or the usage error)
//                    and prints `NAME STATUS` per subdirectory (STATUS: the exit status it would
//                    have had); exit 0 once all are judged
//
// --min-rate HZ      setpoint rate floor (default 20)
// --max-gap S        longest allowed silence between two setpoints (default 0.5: PX4 needs
//                    setpoints at 2 Hz or more to stay in OFFBOARD; the 20 Hz schedule is
//                    judged by rate and rate-tail, not by one late wake-up of a busy machine)
// --min-tail S       zero setpoints must be streamed this long after the last command
//                    (default 0.4; the program streams 0.5 s)
// --hb-tol F         tolerance of the mean heartbeat interval, fraction of 1 s (default 0.2)
// --hb-late S        how far one heartbeat may lag its 1 s grid (default 0.5 s)
// --min-heartbeats N (default 2)
// --max-speed V      speed-norm limit of every setpoint, m/s (default 1; + 1e-6)
// --max-yaw-rate W   |yaw_rate| limit, rad/s (default 1; + 1e-6)
// --sysid N --compid N   our ids (default 255/190)
// --csv-digits N     significant digits steps.csv prints u with (default: the most any u value
//                    shows); a value whose N-digit decimal does not pin one float32 down (it is
//                    within rounding of a float32 midpoint) accepts either neighbour, reported
// --strict-digits    fail on such ambiguous values instead
// --allow-all-hover  pass even when every steps.csv command is zero (else the value check
//                    would prove nothing)
// --allow-stale      pass the hold criterion whatever it finds (report only)
// --stale-s S        the program's px4.stale_command_s (default 0.5): a command older than
//                    this becomes zero (judged on time_boot_ms, the program's clock)
// --frame N          the coordinate_frame every setpoint must carry: the program's
//                    px4.setpoint_frame (default 1, MAV_FRAME_LOCAL_NED; body_ned is 8). With
//                    local_ned the values are the command rotated by the ATTITUDE yaw, which
//                    the peer reports as 0, so they still equal steps.csv's
//
// Criteria, by id:
//  crc               no frame failed node-mavlink's CRC check (CRC_EXTRA of its registry)
//  framing           every datagram holds whole valid frames: no unknown msgid, no leftover or
//                    leading junk bytes
//  msgids            only HEARTBEAT (0), SET_POSITION_TARGET_LOCAL_NED (84) and COMMAND_LONG
//                    (76); 0 and 84 present
//  protocol          MAVLink 2 (0xFD), unsigned, incompat/compat flags 0
//  truncation        payload length = full length less trailing zero bytes (MAVLink 2 rule)
//  ids               every frame from sysid/compid 255/190, one source address
//  seq               the sequence number goes up by 1 (mod 256) from frame to frame
//  heartbeat-fields  type 18, autopilot 8, base_mode 0, custom_mode 0, system_status 4,
//                    mavlink_version 3
//  heartbeat-interval  >= min-heartbeats; mean interval within 1 s +- hb-tol; on a fixed 1 s
//                    grid: no heartbeat more than hb-late behind it (a drifting period is not)
//  heartbeat-coverage  heartbeats span the session: no more than 1 s + hb-late without one
//                    between the first and the last frame
//  frame / mask / unused / targets  coordinate_frame --frame, type_mask 0x05C7, x y z afx afy afz yaw
//                    exactly 0, target 1/1 (the peer's sysid/compid)
//  time-boot         time_boot_ms never decreases
//  rate              mean setpoint rate over the stream (first to last setpoint) >= min-rate
//  rate-tail         rate of the zero stream after the last command >= min-rate: there only
//                    the timer sends, so this measures the timer alone
//  gap               no gap between consecutive setpoints > max-gap
//  tail              the stream ends with zeros lasting >= min-tail (time_boot_ms)
//  values-order      every steps.csv row's (u_vx,u_vy,u_vz,u_wz), rounded to float32
//                    (Math.fround), appears in the setpoint sequence in order (subsequence,
//                    exact float32 equality)
//  values-set        every setpoint is one of the rows' values or all zero (hover)
//  hold              every setpoint is the latest command or zero: zeros before row 0;
//                    between rows i and i+1 row i's value, or zero once row i is older than
//                    stale-s (time_boot_ms; then zero until row i+1), never row i older than
//                    stale-s; after the last row that row then zeros only (stop hold)
//  nontrivial        at least one row commands a non-zero velocity
//  speed / yaw-rate  |(vx,vy,vz)| <= max-speed + 1e-6, |yaw_rate| <= max-yaw-rate + 1e-6
import fs from 'node:fs';

function usage(msg) {
  process.stderr.write(`check.mjs: ${msg}\n`);
  process.exit(2);
}

// A peer report or steps.csv that cannot be judged (exit status 2).
class UsageError extends Error {}

const o = {
  peer: null, steps: null, dir: null, minRate: 20, maxGap: 0.5, minTail: 0.4, hbTol: 0.2, hbLate: 0.5, minHeartbeats: 2,
  maxSpeed: 1, maxYawRate: 1, sysid: 255, compid: 190, csvDigits: null, strictDigits: false,
  allowAllHover: false, allowStale: false, staleS: 0.5, frame: 1,
};
{
  const argv = process.argv.slice(2);
  const num = (i, name) => {
    const v = argv[i] === undefined ? NaN : Number(argv[i]);
    if (!Number.isFinite(v)) usage(`${name} needs a number`);
    return v;
  };
  const numeric = {
    '--min-rate': 'minRate', '--max-gap': 'maxGap', '--min-tail': 'minTail', '--hb-tol': 'hbTol', '--hb-late': 'hbLate',
    '--min-heartbeats': 'minHeartbeats', '--max-speed': 'maxSpeed', '--max-yaw-rate': 'maxYawRate',
    '--sysid': 'sysid', '--compid': 'compid', '--csv-digits': 'csvDigits', '--stale-s': 'staleS',
    '--frame': 'frame',
  };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '--peer') o.peer = argv[++i];
    else if (a === '--steps') o.steps = argv[++i];
    else if (a === '--dir') o.dir = argv[++i];
    else if (numeric[a]) o[numeric[a]] = num(++i, a);
    else if (a === '--strict-digits') o.strictDigits = true;
    else if (a === '--allow-all-hover') o.allowAllHover = true;
    else if (a === '--allow-stale') o.allowStale = true;
    else if (a === '-h' || a === '--help') {
      // the leading comment block is the help
      const lines = fs.readFileSync(new URL(import.meta.url), 'utf8').split('\n').slice(1);
      const end = lines.findIndex((l) => !l.startsWith('//'));
      process.stdout.write(lines.slice(0, end).map((l) => l.slice(3)).join('\n') + '\n');
      process.exit(0);
    }
    else usage(`unknown argument ${a}`);
  }
  if (!o.dir && (!o.peer || !o.steps)) usage('usage: check.mjs --peer PEER.json --steps steps.csv [options] | --dir DIR [options]');
}

function readPeer(path) {
  try {
    return JSON.parse(fs.readFileSync(path, 'utf8'));
  } catch (e) {
    throw new UsageError(`${path}: ${e.message}`);
  }
}

// ---- steps.csv ----
const U_COLS = ['u_vx', 'u_vy', 'u_vz', 'u_wz'];
// {line, frame, t, text: [4 strings], value: [4 doubles]} per row
function readSteps(path) {
  const rows = [];
  let text;
  try {
    text = fs.readFileSync(path, 'utf8');
  } catch (e) {
    throw new UsageError(`${path}: ${e.message}`);
  }
  const lines = text.split(/\r?\n/).filter((l) => l.length > 0);
  if (lines.length === 0) throw new UsageError(`${path}: empty`);
  const header = lines[0].split(',');
  const col = (name) => {
    const k = header.indexOf(name);
    if (k < 0) throw new UsageError(`${path}: no column ${name}`);
    return k;
  };
  const ku = U_COLS.map(col);
  const kf = header.indexOf('frame');
  const kt = header.indexOf('t');
  for (let i = 1; i < lines.length; i++) {
    const c = lines[i].split(',');
    const txt = ku.map((k) => (c[k] ?? '').trim());
    const val = txt.map(Number);
    if (txt.some((s) => s === '') || !val.every(Number.isFinite)) {
      throw new UsageError(`${path}:${i + 1}: a command is not a finite number (${txt.join(',')})`);
    }
    rows.push({ line: i + 1, frame: kf >= 0 ? c[kf] : String(i - 1), t: kt >= 0 ? c[kt] : '',
      text: txt, value: val });
  }
  return rows;
}

// Significant digits and decimal exponent of a printed number ("0.00123" -> 3 digits, e -3).
function decimalDigits(s) {
  const m = /^[+-]?(\d*)(?:\.(\d*))?(?:[eE]([+-]?\d+))?$/.exec(s);
  if (!m) return null;
  const intPart = m[1] || '';
  const frac = m[2] || '';
  const exp = Number(m[3] || 0);
  const all = intPart + frac;
  const first = all.search(/[1-9]/);
  if (first < 0) return { digits: 0, lead: 0, zero: true };
  const sig = all.slice(first).replace(/0+$/, '');
  // exponent of the leading significant digit
  const lead = intPart.length - 1 - first + exp;
  return { digits: sig.length, lead, zero: false };
}

const f32buf = new Float32Array(1);
const u32buf = new Uint32Array(f32buf.buffer);
function f32bits(x) {
  f32buf[0] = x;
  return u32buf[0];
}
// Distance in float32 ulps (same sign; across zero the sum of both sides).
function ulps(a, b) {
  const key = (x) => {
    const u = f32bits(x);
    return u & 0x80000000 ? -(u & 0x7fffffff) : u;
  };
  return Math.abs(key(a) - key(b));
}

// Adds each value's float32 candidates (r.cand) and r.zero to the rows; returns how many values
// are ambiguous at the digits steps.csv prints.
function addCandidates(rows, csvDigits) {
  let digits = csvDigits;
  if (digits === null) {
    digits = 1;
    for (const r of rows) for (const s of r.text) {
      const d = decimalDigits(s);
      if (d && d.digits > digits) digits = d.digits;
    }
  }
  // Each value's float32 candidates: fround of the printed value, and of the ends of the
  // interval of numbers that print to it at `digits` significant digits.
  let ambiguous = 0;
  const ambiguousExamples = [];
  for (const r of rows) {
    r.cand = r.text.map((s, k) => {
      const v = r.value[k];
      const d = decimalDigits(s);
      if (!d || d.zero) return [Math.fround(v)];
      const h = 0.5 * 10 ** (d.lead - digits + 1);
      const set = [...new Set([Math.fround(v - h), Math.fround(v), Math.fround(v + h)])];
      if (set.length > 1) {
        ambiguous++;
        if (ambiguousExamples.length < 3) ambiguousExamples.push(`line ${r.line} ${U_COLS[k]}=${s}`);
      }
      return set;
    });
    r.zero = r.value.every((v) => v === 0);
  }
  return { digits, ambiguous, ambiguousExamples };
}

// ---- checks ----
const fmt = (x, n = 3) => (Number.isFinite(x) ? x.toFixed(n) : String(x));
const isZero = (s) => s.vx === 0 && s.vy === 0 && s.vz === 0 && s.yaw_rate === 0;
const matches = (r, v) => r.cand.every((c, k) => c.includes(v[k]));

// Frames: CRC, framing, msgids, protocol, truncation, ids, seq.
function checkFrames({ peer, msgs, counts, o, check }) {
  check('crc', peer.bad_crc === 0 && peer.crc_callbacks === 0,
    `no CRC errors (node-mavlink: ${peer.bad_crc} invalid, ${peer.crc_callbacks} onCrcError)`,
    peer.bad_crc ? (peer.bad_datagrams || []).slice(0, 3).map((b) => `datagram at ${fmt(b.t)} s: ${b.hex}`) : []);
  {
    const e = peer.datagram_errors || {};
    const ok = peer.unknown === 0 && !e.no_valid_frame && !e.leftover_bytes && !e.leading_junk;
    check('framing', ok, `${peer.datagrams} datagrams of whole frames (unknown msgid ${peer.unknown}, ` +
      `no valid frame ${e.no_valid_frame}, leftover ${e.leftover_bytes}, leading junk ${e.leading_junk})`);
  }
  {
    const ids = Object.keys(counts).map(Number).sort((a, b) => a - b);
    const bad = ids.filter((id) => ![0, 76, 84].includes(id));
    check('msgids', bad.length === 0 && counts['0'] > 0 && counts['84'] > 0,
      `msgids ${ids.map((id) => `${id} (${counts[id]})`).join(', ') || 'none'} (allowed 0, 84, 76; 0 and 84 required)`);
  }
  {
    const bad = msgs.filter((m) => m.magic !== 0xfd || m.incompat !== 0 || m.compat !== 0 || m.signed);
    check('protocol', msgs.length > 0 && bad.length === 0, `MAVLink 2, unsigned, flags 0 (${bad.length} of ${msgs.length} not)`,
      bad.slice(0, 3).map((m) => `seq ${m.seq} msgid ${m.msgid}: magic ${m.magic} incompat ${m.incompat} compat ${m.compat}`));
  }
  {
    const bad = msgs.filter((m) => m.expected_len !== null && m.len !== m.expected_len);
    check('truncation', bad.length === 0, `payloads truncated of trailing zeros (${bad.length} not)`,
      bad.slice(0, 3).map((m) => `seq ${m.seq} msgid ${m.msgid}: len ${m.len}, expected ${m.expected_len}`));
  }
  {
    const bad = msgs.filter((m) => m.sysid !== o.sysid || m.compid !== o.compid);
    const senders = peer.senders || [];
    check('ids', bad.length === 0 && senders.length === 1,
      `every frame from ${o.sysid}/${o.compid}, one source address (${bad.length} others; senders ${senders.join(' ')})`);
  }
  {
    const bad = [];
    for (let i = 1; i < msgs.length; i++) {
      if (((msgs[i].seq - msgs[i - 1].seq) & 255) !== 1) bad.push(i);
    }
    check('seq', msgs.length > 0 && bad.length === 0, `sequence +1 per frame (${bad.length} breaks)`,
      bad.slice(0, 3).map((i) => `frame ${i} at ${fmt(msgs[i].t)} s: seq ${msgs[i - 1].seq} -> ${msgs[i].seq}`));
  }
}

// Heartbeats: fields, interval on a 1 s grid, coverage.
function checkHeartbeats({ msgs, hbs, o, check }) {
  {
    const want = { type: 18, autopilot: 8, base_mode: 0, custom_mode: 0, system_status: 4, mavlink_version: 3 };
    const bad = [];
    for (const h of hbs) for (const [k, v] of Object.entries(want)) if (h[k] !== v) bad.push(`seq ${h.seq}: ${k} ${h[k]}, expected ${v}`);
    check('heartbeat-fields', hbs.length > 0 && bad.length === 0,
      `${hbs.length} HEARTBEATs: type 18, autopilot 8, base_mode 0, custom_mode 0, system_status 4, mavlink_version 3`, bad.slice(0, 4));
  }
  {
    const iv = [];
    for (let i = 1; i < hbs.length; i++) iv.push(hbs[i].t - hbs[i - 1].t);
    const lo = 1 - o.hbTol;
    const hi = 1 + o.hbTol;
    const mean = iv.length ? iv.reduce((a, b) => a + b, 0) / iv.length : NaN;
    // A fixed 1 s grid, judged as such: heartbeat k is due at offset + k s, offset the earliest
    // (t_k - k); a late wake-up of a busy machine delays one heartbeat without moving the next
    // (so it is allowed up to hb-late), while a period that is not 1 s (timed from the poll,
    // say) drifts off the grid by the same amount every beat.
    const off = Math.min(...hbs.map((h, k) => h.t - hbs[0].t - k));
    const late = hbs.map((h, k) => [h.t - hbs[0].t - k - off, k]);
    const bad = late.filter(([x]) => x > o.hbLate);
    const worstLate = Math.max(0, ...late.map(([x]) => x));
    check('heartbeat-interval', hbs.length >= o.minHeartbeats && bad.length === 0 && mean >= lo && mean <= hi,
      `${hbs.length} HEARTBEATs (>= ${o.minHeartbeats}) on a 1 s grid: mean interval ${fmt(mean)} s (in [${lo}, ${hi}]), ` +
      `latest ${fmt(worstLate)} s behind it (<= ${o.hbLate}); intervals min ${fmt(Math.min(...iv))}, max ${fmt(Math.max(...iv))}`,
      bad.slice(0, 3).map(([x, k]) => `heartbeat ${k}: ${fmt(x)} s behind the grid`));
  }
  if (msgs.length > 0) {
    const first = msgs[0].t;
    const last = msgs[msgs.length - 1].t;
    const times = [first, ...hbs.map((h) => h.t), last];
    let worst = 0;
    for (let i = 1; i < times.length; i++) worst = Math.max(worst, times[i] - times[i - 1]);
    check('heartbeat-coverage', hbs.length > 0 && worst <= 1 + o.hbLate,
      `longest time without a HEARTBEAT between the first and the last frame ${fmt(worst)} s (<= ${1 + o.hbLate})`);
  } else {
    check('heartbeat-coverage', false, 'no frames');
  }
}

// Setpoint fields: frame, mask, unused, targets, time-boot.
function checkSetpointFields({ sps, target, o, check }) {
  const countBad = (pred) => sps.filter(pred);
  {
    const bad = countBad((s) => s.coordinate_frame !== o.frame);
    const frameName = o.frame === 1 ? 'MAV_FRAME_LOCAL_NED' : o.frame === 8 ? 'MAV_FRAME_BODY_NED' : 'frame';
    check('frame', sps.length > 0 && bad.length === 0, `coordinate_frame ${o.frame} (${frameName}) in all ${sps.length} setpoints (${bad.length} not)`,
      bad.slice(0, 2).map((s) => `seq ${s.seq}: ${s.coordinate_frame}`));
  }
  {
    const bad = countBad((s) => s.type_mask !== 0x05c7);
    check('mask', sps.length > 0 && bad.length === 0, `type_mask 0x05C7 (${bad.length} not)`,
      bad.slice(0, 2).map((s) => `seq ${s.seq}: 0x${s.type_mask.toString(16).padStart(4, '0')}`));
  }
  {
    const unused = ['x', 'y', 'z', 'afx', 'afy', 'afz', 'yaw'];
    const bad = countBad((s) => unused.some((k) => s[k] !== 0));
    check('unused', sps.length > 0 && bad.length === 0, `x y z afx afy afz yaw all 0 (${bad.length} not)`,
      bad.slice(0, 2).map((s) => `seq ${s.seq}: ${unused.map((k) => `${k}=${s[k]}`).join(' ')}`));
  }
  {
    const bad = countBad((s) => s.target_system !== target.system || s.target_component !== target.component);
    check('targets', sps.length > 0 && bad.length === 0, `target ${target.system}/${target.component} (${bad.length} not)`,
      bad.slice(0, 2).map((s) => `seq ${s.seq}: ${s.target_system}/${s.target_component}`));
  }
  {
    let bad = 0;
    for (let i = 1; i < sps.length; i++) if (sps[i].time_boot_ms < sps[i - 1].time_boot_ms) bad++;
    check('time-boot', bad === 0, `time_boot_ms never decreases (${bad} decreases)`);
  }
}

// Rates: rate, gap, tail, rate-tail.
function checkRates({ sps, o, check }) {
  if (sps.length >= 2) {
    const t = sps.map((s) => s.t);
    const span = t[t.length - 1] - t[0];
    const rate = (t.length - 1) / span;
    check('rate', rate >= o.minRate, `mean setpoint rate ${fmt(rate, 1)} Hz over ${fmt(span)} s (>= ${o.minRate})`);
    let gap = 0;
    let at = 0;
    for (let i = 1; i < t.length; i++) if (t[i] - t[i - 1] > gap) { gap = t[i] - t[i - 1]; at = t[i - 1]; }
    check('gap', gap <= o.maxGap, `longest gap between setpoints ${fmt(gap)} s (<= ${o.maxGap}) at ${fmt(at)} s`);
    let k = sps.length;
    while (k > 0 && isZero(sps[k - 1])) k--; // sps[k..] is the zero tail
    const tailN = sps.length - k;
    // On the program's clock (time_boot_ms): it promises zero for stop_hold_s after its last
    // command by that clock; arrival times would add the peer's and the sender's scheduling.
    const tb = sps.map((s) => s.time_boot_ms / 1000);
    const tailStart = k > 0 ? tb[k - 1] : tb[0]; // from the last non-zero setpoint on
    const tailDur = tb[tb.length - 1] - tailStart;
    check('tail', tailN > 0 && tailDur >= o.minTail,
      `the stream ends with ${tailN} zero setpoints over ${fmt(tailDur)} s after the last command (>= ${o.minTail})`);
    const tailRate = tailN >= 2 ? (tailN - 1) / (t[t.length - 1] - t[k]) : NaN;
    check('rate-tail', tailRate >= o.minRate, `timer rate in the zero tail ${fmt(tailRate, 1)} Hz (>= ${o.minRate})`);
  } else {
    for (const id of ['rate', 'gap', 'tail', 'rate-tail']) check(id, false, `${sps.length} setpoints`);
  }
}

// Values: values-order (returns each row's first matching setpoint, -1 if none) and values-set.
function checkValues({ rows, sps, spv, check }) {
  const match = new Array(rows.length).fill(-1);
  {
    let ptr = 0;
    let failed = null;
    for (let i = 0; i < rows.length; i++) {
      let j = ptr;
      while (j < spv.length && !matches(rows[i], spv[j])) j++;
      if (j === spv.length) { failed = i; break; }
      match[i] = j;
      ptr = j + 1;
    }
    const detail = [];
    if (failed !== null) {
      const r = rows[failed];
      const want = r.cand.map((c) => c[0]);
      detail.push(`steps.csv line ${r.line} (frame ${r.frame}, t ${r.t}): (${r.text.join(', ')}) -> float32 (${want.join(', ')})`);
      const from = failed > 0 ? match[failed - 1] + 1 : 0;
      detail.push(failed > 0 ? `after setpoint #${from - 1} (seq ${sps[from - 1].seq}) matched line ${rows[failed - 1].line}` : 'from the first setpoint');
      // the nearest setpoints in float32 ulps, to tell a rounding slip from a wrong command
      let best = null;
      for (let j = from; j < spv.length; j++) {
        const d = spv[j].map((v, k) => ulps(v, want[k]));
        const worst = Math.max(...d);
        if (best === null || worst < best.worst) best = { j, d, worst };
      }
      if (best) {
        detail.push(`nearest later setpoint #${best.j} (seq ${sps[best.j].seq}, ${fmt(sps[best.j].t)} s): ` +
          `(${spv[best.j].join(', ')}), ulps off (${best.d.join(', ')})`);
      }
      const present = spv.findIndex((v) => matches(r, v));
      if (present >= 0 && present < from) detail.push(`that value was sent earlier, at setpoint #${present}: out of order`);
    }
    check('values-order', rows.length > 0 && failed === null,
      `${failed === null ? rows.length : failed} of ${rows.length} steps.csv commands found in order, as float32, ` +
      `among ${sps.length} setpoints`, detail);
  }
  {
    const bad = [];
    spv.forEach((v, j) => {
      if (!isZero(sps[j]) && !rows.some((r) => matches(r, v))) bad.push(j);
    });
    check('values-set', bad.length === 0, `every setpoint is a steps.csv command or zero (${bad.length} not)`,
      bad.slice(0, 3).map((j) => `setpoint #${j} (seq ${sps[j].seq}, ${fmt(sps[j].t)} s): (${spv[j].join(', ')})`));
  }
  return match;
}

// The hold criterion.
function checkHold({ rows, sps, spv, match, o, check }) {
  if (match.every((m) => m >= 0) && rows.length > 0) {
    // The promise, judged on the program's own clock (time_boot_ms), never on arrival times: a
    // setpoint is the latest command, a repeat of it, or zero; zero between commands only once
    // the latest is older than stale-s (the stale-command failsafe: a late frame on a busy
    // machine), and then zero until the next command; a command older than stale-s is not
    // repeated. The age of row i is taken from the first setpoint carrying it (the program
    // sends a new command at once); time_boot_ms is whole milliseconds, hence the 1 ms.
    const bad = [];
    const last = rows.length - 1;
    const staleMs = o.staleS * 1000;
    const same = (a, b) => a.cand.every((c, k) => c.some((v) => b.cand[k].includes(v)));
    let zeroSeen = false;
    let staleSince = -1; // the row whose failsafe zero was seen
    let i = -1; // the latest row matched at or before j
    for (let j = 0; j < spv.length; j++) {
      while (i + 1 < rows.length && match[i + 1] <= j) i++;
      let ok;
      let why = '';
      if (i < 0) ok = isZero(sps[j]);
      else if (i < last) {
        const age = sps[j].time_boot_ms - sps[match[i]].time_boot_ms;
        const repeat = matches(rows[i], spv[j]);
        if (repeat && !rows[i].zero) {
          // identical consecutive rows: the first setpoint may be the older row's repeat
          const ageKnown = i === 0 || !same(rows[i], rows[i - 1]);
          ok = staleSince !== i && !(ageKnown && age > staleMs + 1);
          if (!ok) why = staleSince === i ? ' (after its failsafe zero)' : ` (${age} ms old: stale)`;
        } else if (repeat || isZero(sps[j])) {
          ok = repeat || age >= staleMs - 1;
          if (ok && !repeat) staleSince = i;
          if (!ok) why = ` (zero when the command was ${age} ms old, < ${staleMs} ms)`;
        } else ok = false;
      } else {
        // after the last row: its value, then zeros only (stop hold)
        if (isZero(sps[j]) && j > match[last]) zeroSeen = true;
        ok = zeroSeen ? isZero(sps[j]) : matches(rows[last], spv[j]);
      }
      if (!ok) bad.push({ j, i, why });
    }
    check('hold', o.allowStale || bad.length === 0,
      `every setpoint is the latest command, a repeat, or the failsafe's zero (${bad.length} not${o.allowStale && bad.length ? ', allowed' : ''})`,
      bad.slice(0, 3).map(({ j, i, why }) => `setpoint #${j} (seq ${sps[j].seq}, ${fmt(sps[j].t)} s): (${spv[j].join(', ')}) ` +
        (i < 0 ? 'before the first command' : `while the latest is line ${rows[i].line} (${rows[i].text.join(', ')})${why}`)));
  } else {
    check('hold', false, 'not judged: values-order failed');
  }
}

// nontrivial, and the digits note.
function checkCommands({ rows, digits, ambiguous, ambiguousExamples, o, check }) {
  {
    const nz = rows.filter((r) => !r.zero).length;
    check('nontrivial', nz > 0 || o.allowAllHover, `${nz} of ${rows.length} steps.csv commands are non-zero` +
      (nz === 0 ? ' (every command is hover: the value check proves little)' : ''));
  }
  if (ambiguous > 0) {
    check('digits', !o.strictDigits,
      `${ambiguous} steps.csv values at ${digits} significant digits do not fix one float32 (accepted either neighbour); print u with %.17g for an exact check`,
      ambiguousExamples);
  }
}

// Limits: speed, yaw-rate.
function checkLimits({ sps, o, check }) {
  const tol = 1e-6;
  const bad = sps.map((s, j) => [Math.hypot(s.vx, s.vy, s.vz), j]).filter(([n]) => !(n <= o.maxSpeed + tol));
  const maxN = Math.max(0, ...sps.map((s) => Math.hypot(s.vx, s.vy, s.vz)));
  check('speed', bad.length === 0, `speed norm <= ${o.maxSpeed} m/s + 1e-6 (max ${maxN.toPrecision(9)}; ${bad.length} over)`,
    bad.slice(0, 2).map(([n, j]) => `setpoint #${j} (seq ${sps[j].seq}): ${n.toPrecision(9)} m/s`));
  const badW = sps.filter((s) => !(Math.abs(s.yaw_rate) <= o.maxYawRate + tol));
  check('yaw-rate', badW.length === 0, `|yaw_rate| <= ${o.maxYawRate} rad/s + 1e-6 (${badW.length} over)`);
}

// Every criterion on one peer report and steps.csv; returns {results, text, status}: text is
// the report check.mjs prints, status its exit status (0 all pass, 1 some fail).
function judge(peer, rows, o) {
  const results = [];
  const c = {
    peer, rows, o,
    ...addCandidates(rows, o.csvDigits),
    check: (id, ok, what, detail = []) => {
      results.push({ id, ok, what, detail: Array.isArray(detail) ? detail : [detail] });
    },
    msgs: peer.messages || [],
    hbs: (peer.heartbeats || []).filter((h) => h.sysid === o.sysid && h.compid === o.compid),
    sps: peer.setpoints || [],
    counts: peer.counts || {},
    target: { system: peer.peer?.options?.sysid ?? 1, component: peer.peer?.options?.compid ?? 1 },
  };
  c.spv = c.sps.map((s) => [s.vx, s.vy, s.vz, s.yaw_rate]);
  checkFrames(c);
  checkHeartbeats(c);
  checkSetpointFields(c);
  checkRates(c);
  c.match = checkValues(c);
  checkHold(c);
  checkCommands(c);
  checkLimits(c);
  return { results, text: reportText(peer, c, results), status: results.every((r) => r.ok) ? 0 : 1 };
}

// ---- report ----
function reportText(peer, { sps, hbs, rows }, results) {
  const failed = results.filter((r) => !r.ok);
  let text = `node-mavlink ${peer.peer?.node_mavlink} (mavlink-mappings ${peer.peer?.mavlink_mappings}, node ${peer.peer?.node}): ` +
    `${sps.length} setpoints, ${hbs.length} heartbeats, ${rows.length} steps.csv rows\n`;
  for (const r of results) {
    const label = !r.ok ? 'FAIL' : r.id === 'digits' ? 'NOTE' : 'PASS';
    text += `${label} [${r.id}] ${r.what}\n`;
    if (!r.ok || r.id === 'digits') for (const d of r.detail) text += `       ${d}\n`;
  }
  text += failed.length === 0
    ? `check: PASS (${results.length} criteria)\n`
    : `check: FAIL (${failed.length} of ${results.length} criteria: ${failed.map((r) => r.id).join(', ')})\n`;
  return text;
}

// One case: {text, status}; a report or steps.csv that cannot be read is status 2.
function judgeFiles(peerPath, stepsPath) {
  try {
    const peer = readPeer(peerPath);
    return judge(peer, readSteps(stepsPath), o);
  } catch (e) {
    if (!(e instanceof UsageError)) throw e;
    return { text: `check.mjs: ${e.message}\n`, status: 2 };
  }
}

if (o.dir) {
  if (!fs.statSync(o.dir, { throwIfNoEntry: false })?.isDirectory()) usage(`--dir ${o.dir}: no such folder`);
  const names = fs.readdirSync(o.dir, { withFileTypes: true })
    .filter((d) => d.isDirectory() && fs.existsSync(`${o.dir}/${d.name}/peer.json`)).map((d) => d.name).sort();
  if (names.length === 0) usage(`--dir ${o.dir}: no case folder with a peer.json in it`);
  let lines = '';
  for (const name of names) {
    const d = `${o.dir}/${name}`;
    const { text, status } = judgeFiles(`${d}/peer.json`, `${d}/steps.csv`);
    fs.writeFileSync(`${d}/check.txt`, text);
    lines += `${name} ${status}\n`;
  }
  process.stdout.write(lines);
  process.exit(0);
}
const { text, status } = judgeFiles(o.peer, o.steps);
if (status === 2) process.stderr.write(text);
else process.stdout.write(text);
process.exit(status);
