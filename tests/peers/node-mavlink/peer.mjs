#!/usr/bin/env node
// A PX4 stand-in over UDP for end-to-end tests: it decodes everything it receives with
// node-mavlink (an independent MAVLink implementation) and answers like PX4's MAVLink UDP
// instance does, then writes what it saw as JSON for check.mjs.
//
//   node peer.mjs [--port P] [--out FILE.json] [--idle S] [--max S] [options]
//
// --port P      bind 127.0.0.1:P (0, the default: an ephemeral port); prints `listening PORT`
//               on stdout once bound
// --out FILE    the JSON report (default: stdout). Given several times, one listener per
//               --out, each on its own ephemeral port (--port 0) with its own state and report,
//               none seeing another's traffic: several independent PX4s in one process (the
//               checker self-test runs its cases at once so); prints one `listening PORT` line
//               per --out, in their order, once all are bound
// --idle S      a listener finishes S seconds after its last datagram, once one was received
//               (default 3)
// --max S       finish after S seconds whatever happens (default 60)
// --hb-stop S   stop sending HEARTBEAT S seconds after the first contact (a lost autopilot;
//               default: never)
// --no-attitude send no ATTITUDE
// --sysid N / --compid N      the autopilot's ids (default 1/1)
// --base-mode N / --custom-mode N   the HEARTBEAT's modes (default 0x81: custom mode enabled |
//               armed; 0x00030000: PX4 POSCTL)
//
// As PX4: from the first datagram on it sends HEARTBEAT at 1 Hz (one at once) and ATTITUDE
// (level, at rest) at 50 Hz to the address the latest datagram came from; COMMAND_LONG gets a
// COMMAND_ACK (accepted); MAV_CMD_COMPONENT_ARM_DISARM (400) sets or clears the armed flag and
// MAV_CMD_DO_SET_MODE (176) sets custom_mode = param2 << 16 | param3 << 24, so a HEARTBEAT after
// it confirms the mode.
//
// Exit status: 0 when every report was written after traffic, 2 when a listener received
// nothing (its report is still written), 1 on a usage error.
import dgram from 'node:dgram';
import fs from 'node:fs';
import { createRequire } from 'node:module';
import { decodePacket, serialize, splitDatagram, minimal, common } from './mav.mjs';

function usage(msg) {
  process.stderr.write(`peer.mjs: ${msg}\n`);
  process.exit(1);
}

const opts = {
  port: 0, outs: [], idle: 3, max: 60, hbStop: null, attitude: true,
  sysid: 1, compid: 1, baseMode: 0x81, customMode: 3 << 16,
};
{
  const argv = process.argv.slice(2);
  const num = (i, name) => {
    const s = argv[i];
    const v = s === undefined ? NaN : Number(s);
    if (!Number.isFinite(v)) usage(`${name} needs a number`);
    return v;
  };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '--port') opts.port = num(++i, a);
    else if (a === '--out') { const f = argv[++i]; if (!f) usage('--out needs a file'); opts.outs.push(f); }
    else if (a === '--idle') opts.idle = num(++i, a);
    else if (a === '--max') opts.max = num(++i, a);
    else if (a === '--hb-stop') opts.hbStop = num(++i, a);
    else if (a === '--no-attitude') opts.attitude = false;
    else if (a === '--sysid') opts.sysid = num(++i, a);
    else if (a === '--compid') opts.compid = num(++i, a);
    else if (a === '--base-mode') opts.baseMode = num(++i, a);
    else if (a === '--custom-mode') opts.customMode = num(++i, a);
    else if (a === '-h' || a === '--help') {
      process.stdout.write(fs.readFileSync(new URL(import.meta.url), 'utf8')
        .split('\n').filter((l) => l.startsWith('//')).map((l) => l.slice(3)).join('\n') + '\n');
      process.exit(0);
    } else usage(`unknown argument ${a}`);
  }
  if (opts.outs.length > 1 && opts.port !== 0) usage('several --out need --port 0 (one ephemeral port each)');
}

function packageVersion(name) {
  try {
    const require = createRequire(import.meta.url);
    const dir = require.resolve(name).replace(/(node_modules\/[^/]+)\/.*$/, '$1');
    return JSON.parse(fs.readFileSync(`${dir}/package.json`, 'utf8')).version;
  } catch {
    return null;
  }
}

const t0 = performance.now();
const now = () => (performance.now() - t0) / 1000; // monotonic seconds since start

const peerInfo = {
  node: process.version,
  node_mavlink: packageVersion('node-mavlink'),
  mavlink_mappings: packageVersion('mavlink-mappings'),
};

function emptyReport(out) {
  const { outs, port, ...rest } = opts;
  return {
    peer: { ...peerInfo, port: null, options: { port, out, ...rest } },
    first_rx: null,
    last_rx: null,
    finished: null,
    finish_reason: null,
    datagrams: 0,
    bytes: 0,
    senders: [],
    counts: {}, // msgid -> valid, CRC-checked frames
    bad_crc: 0, // splitter.invalidPackages summed over datagrams
    crc_callbacks: 0, // onCrcError calls
    unknown: 0, // frames with a msgid node-mavlink has no CRC_EXTRA for
    datagram_errors: { no_valid_frame: 0, leftover_bytes: 0, leading_junk: 0, several_frames: 0 },
    bad_datagrams: [], // hex of the first few datagrams that held an error
    times: {}, // msgid -> arrival times (s)
    messages: [], // every frame's header: t, msgid, seq, sysid, compid, len, expected_len, ...
    heartbeats: [],
    setpoints: [],
    commands: [],
    sent: { heartbeat: 0, attitude: 0, command_ack: 0, errors: 0 },
  };
}

// One PX4 on one UDP socket: its own sequence counter, armed flag, mode, timers and report.
class Listener {
  constructor(out) {
    this.out = out; // null: stdout
    this.report = emptyReport(out);
    this.sock = dgram.createSocket('udp4');
    this.remote = null; // {address, port} of the latest datagram
    this.firstContact = null;
    this.seq = 0;
    this.armed = (opts.baseMode & 0x80) !== 0;
    this.customMode = opts.customMode;
    this.hbTimer = null;
    this.attTimer = null;
    this.sock.on('message', (buf, rinfo) => this.onDatagram(buf, rinfo));
    this.sock.on('error', (err) => {
      process.stderr.write(`peer.mjs: ${err.message}\n`);
      process.exit(1);
    });
  }

  bind(port) {
    return new Promise((resolve) => this.sock.bind(port, '127.0.0.1', () => {
      this.report.peer.port = this.sock.address().port;
      resolve(this.report.peer.port);
    }));
  }

  send(message) {
    if (!this.remote) return false;
    const buf = serialize(message, opts.sysid, opts.compid, this.seq++);
    this.sock.send(buf, this.remote.port, this.remote.address, (err) => { if (err) this.report.sent.errors++; });
    return true;
  }

  sendHeartbeat() {
    if (opts.hbStop !== null && this.firstContact !== null && now() - this.firstContact >= opts.hbStop) return;
    const hb = new minimal.Heartbeat();
    hb.type = 2; // MAV_TYPE_QUADROTOR
    hb.autopilot = 12; // MAV_AUTOPILOT_PX4
    hb.baseMode = (opts.baseMode & ~0x80) | (this.armed ? 0x80 : 0);
    hb.customMode = this.customMode;
    hb.systemStatus = 4; // MAV_STATE_ACTIVE
    hb.mavlinkVersion = 3;
    if (this.send(hb)) this.report.sent.heartbeat++;
  }

  sendAttitude() {
    const att = new common.Attitude();
    att.timeBootMs = Math.round(now() * 1000) >>> 0;
    if (this.send(att)) this.report.sent.attitude++;
  }

  onCommand(rec, f) {
    this.report.commands.push({ t: rec.t, seq: rec.seq, sysid: rec.sysid, compid: rec.compid, ...f });
    if (f.target_system !== opts.sysid) return; // not for us: PX4 stays silent
    if (f.command === 400) this.armed = f.param1 === 1;
    if (f.command === 176) this.customMode = ((f.param2 & 0xff) << 16 | (f.param3 & 0xff) << 24) >>> 0;
    const ack = new common.CommandAck();
    ack.command = f.command;
    ack.result = 0; // MAV_RESULT_ACCEPTED
    ack.targetSystem = rec.sysid;
    ack.targetComponent = rec.compid;
    if (this.send(ack)) this.report.sent.command_ack++;
  }

  onDatagram(buf, rinfo) {
    const report = this.report;
    const t = now();
    report.datagrams++;
    report.bytes += buf.length;
    if (report.first_rx === null) report.first_rx = t;
    report.last_rx = t;
    const from = `${rinfo.address}:${rinfo.port}`;
    if (!report.senders.includes(from)) report.senders.push(from);
    this.remote = { address: rinfo.address, port: rinfo.port };
    const r = this.split(buf);
    this.countErrors(buf, t, r);
    for (const packet of r.packets) this.record(decodePacket(packet), t);
    if (this.firstContact === null) {
      this.firstContact = t;
      this.sendHeartbeat();
      this.hbTimer = setInterval(() => this.sendHeartbeat(), 1000);
      if (opts.attitude) this.attTimer = setInterval(() => this.sendAttitude(), 20);
    }
  }

  // node-mavlink splits, CRC-checks and parses one datagram.
  split(buf) {
    let r;
    try {
      r = splitDatagram(buf);
    } catch (e) {
      r = { packets: [], valid: 0, invalid: 0, crcErrors: 0, unknown: 0, leftover: buf.length,
        leadingJunk: false, exception: String(e) };
    }
    return r;
  }

  record(rec, t) {
    const report = this.report;
    rec.t = t;
    const id = String(rec.msgid);
    report.counts[id] = (report.counts[id] || 0) + 1;
    (report.times[id] ||= []).push(t);
    const { fields, ...header } = rec;
    report.messages.push(header);
    const base = { t, seq: rec.seq, sysid: rec.sysid, compid: rec.compid };
    if (rec.msgid === 0) report.heartbeats.push({ ...base, ...fields });
    else if (rec.msgid === 84) report.setpoints.push({ ...base, ...fields });
    else if (rec.msgid === 76) this.onCommand(rec, fields);
  }

  countErrors(buf, t, r) {
    const report = this.report;
    report.bad_crc += r.invalid;
    report.crc_callbacks += r.crcErrors;
    report.unknown += r.unknown;
    const errs = report.datagram_errors;
    if (r.packets.length === 0) errs.no_valid_frame++;
    if (r.leftover > 0) errs.leftover_bytes++;
    if (r.leadingJunk) errs.leading_junk++;
    if (r.packets.length > 1) errs.several_frames++;
    const bad = r.invalid || r.unknown || r.leftover || r.leadingJunk || r.packets.length === 0;
    if (bad && report.bad_datagrams.length < 10) {
      report.bad_datagrams.push({ t, hex: buf.toString('hex'), ...(r.exception ? { error: r.exception } : {}) });
    }
  }

  // Finishes on idle or max; true once finished.
  poll(t) {
    if (this.report.last_rx !== null && t - this.report.last_rx > opts.idle) this.finish('idle');
    else if (t > opts.max) this.finish('max');
    return this.report.finished !== null;
  }

  finish(reason) {
    const report = this.report;
    if (report.finished !== null) return;
    report.finished = now();
    report.finish_reason = reason;
    clearInterval(this.hbTimer);
    clearInterval(this.attTimer);
    const text = JSON.stringify(report, null, 1) + '\n';
    if (this.out) fs.writeFileSync(this.out, text);
    else process.stdout.write(text);
    this.sock.close();
    if (report.datagrams === 0) process.exitCode = 2;
  }
}

const listeners = (opts.outs.length ? opts.outs : [null]).map((out) => new Listener(out));
process.exitCode = 0;
const watch = setInterval(() => {
  const t = now();
  if (listeners.map((l) => l.poll(t)).every(Boolean)) clearInterval(watch);
}, 50);
for (const sig of ['SIGINT', 'SIGTERM']) {
  process.on(sig, () => {
    for (const l of listeners) l.finish(sig);
    clearInterval(watch);
  });
}
Promise.all(listeners.map((l) => l.bind(opts.port))).then((ports) => {
  process.stdout.write(ports.map((p) => `listening ${p}\n`).join(''));
});
