#!/usr/bin/env python3
"""A stand-in for `tcmpc-ibvs replay --px4 udp://...`, for check_selftest.sh only.

It streams what the real program streams (HEARTBEAT at 1 Hz as sysid 255 / compid 190, and
SET_POSITION_TARGET_LOCAL_NED from a timer plus one at every camera frame, zeros before the
first frame and for --post seconds after the last), writes the matching steps.csv, and can
plant one fault at a time so that the self-test can prove check.mjs fails on it. Its MAVLink 2
encoder is written here from the protocol facts (struct and a CRC-16/MCRF4XX), independently of
node-mavlink; --selftest checks it against the known frames of the reference.

Exit status: 0 done, 3 the autopilot's HEARTBEAT was not heard within --wait-hb seconds, 4 it
was heard and then lost for more than --loss seconds (as tcmpc-ibvs).

--cases FILE runs several such streams at once in this one process, each from its own socket to
its own --port: every line of FILE holds one stream's options (NAME --port P --steps F [fault
options]); one event loop serves them all, at most --jobs at a time (the next starts as one
ends), and `NAME STATUS` is printed per stream as it ends (STATUS as the exit status above; the
process exits 0 once all have ended).
"""
import argparse
import math
import select
import shlex
import socket
import struct
import sys
import time

CRC_EXTRA = {0: 50, 30: 39, 76: 152, 84: 143}


def x25(data, crc=0xFFFF):
    for b in data:
        tmp = (b ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def frame(msgid, payload, seq, sysid, compid, pad=0, bad_crc=False):
    n = len(payload)
    while n > 1 and payload[n - 1] == 0:
        n -= 1
    payload = payload[:n] + bytes(pad)  # pad: a C++ struct's sizeof with padding, say
    header = bytes([0xFD, len(payload), 0, 0, seq & 0xFF, sysid, compid,
                    msgid & 0xFF, (msgid >> 8) & 0xFF, (msgid >> 16) & 0xFF])
    crc = x25(header[1:] + payload + bytes([CRC_EXTRA[msgid]]))
    if bad_crc:
        crc ^= 0x0100  # one flipped bit in the CRC's second byte
    return header + payload + struct.pack('<H', crc)


def heartbeat_payload(type_=18, autopilot=8, base_mode=0, custom_mode=0, status=4, version=3):
    return struct.pack('<IBBBBB', custom_mode, type_, autopilot, base_mode, status, version)


def setpoint_payload(time_boot_ms, v, mask=0x05C7, frame_=8, target=(1, 1), x=0.0):
    vx, vy, vz, wz = v
    return struct.pack('<I11fHBBB', time_boot_ms, x, 0.0, 0.0, vx, vy, vz, 0.0, 0.0, 0.0,
                       0.0, wz, mask, target[0], target[1], frame_)


def f32(x):
    return struct.unpack('<f', struct.pack('<f', x))[0]


def next_f32_up(x):
    (i,) = struct.unpack('<I', struct.pack('<f', x))
    i = i + 1 if x >= 0 else i - 1
    return struct.unpack('<f', struct.pack('<I', i))[0]


def selftest():
    """The known frames of the MAVLink reference, encoded here."""
    hx = bytes.fromhex
    cases = [
        (frame(0, heartbeat_payload(6, 8, 0, 0, 0, 3), 3, 255, 0),
         hx('fd 09 00 00 03 ff 00 00 00 00 00 00 00 00 06 08 00 00 03 c5 a5')),
        (frame(0, heartbeat_payload(2, 3, 0x59, 5, 3, 3), 239, 1, 2),
         hx('fd 09 00 00 ef 01 02 00 00 00 05 00 00 00 02 03 59 03 03 2e 73')),
        (frame(84, setpoint_payload(0, (1.0, 0.5, -0.2, 0.1)), 0, 255, 190),
         hx('fd 35 00 00 00 ff be 54 00 00' + ' 00' * 16 + ' 00 00 80 3f 00 00 00 3f cd cc 4c be'
            + ' 00' * 16 + ' cd cc cc 3d c7 05 01 01 08 10 60')),
    ]
    ok = True
    for got, want in cases:
        if got != want:
            ok = False
            print(f'fake_sender selftest: {got.hex()} != {want.hex()}', file=sys.stderr)
    return ok


def commands(n):
    """n deterministic commands (vx, vy, vz, wz) as doubles, like a servo run: hover while
    acquiring, then a varying command, the limiter active on some rows (speed exactly 1), one
    dropout to hover mid-run and one row that repeats the previous one."""
    rows = []
    for i in range(n):
        if i < 3 or i == n // 2:
            rows.append((0.0, 0.0, 0.0, 0.0))
            continue
        if i == n // 2 + 3:
            rows.append(rows[-1])
            continue
        v = [1.3 * math.sin(0.37 * i + 0.1), 0.31 * math.cos(0.23 * i) + 0.01 * i,
             -0.1 + 0.05 * math.sin(1.7 * i)]
        norm = math.sqrt(sum(c * c for c in v))
        if norm > 1.0:  # the safety limiter: rescale to 1 m/s
            v = [c / norm for c in v]
        rows.append((v[0], v[1], v[2], 0.5 * math.sin(0.11 * i + 0.3)))
    return rows


def parser():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--host', default='127.0.0.1')
    p.add_argument('--port', type=int)
    p.add_argument('--steps', help='steps.csv to write')
    p.add_argument('--frames', type=int, default=36)
    p.add_argument('--fps', type=float, default=30.0)
    p.add_argument('--rate', type=float, default=30.0, help='setpoint timer, Hz')
    p.add_argument('--hb-rate', type=float, default=1.0)
    p.add_argument('--pre', type=float, default=0.3, help='zeros before the first frame, s')
    p.add_argument('--post', type=float, default=0.5, help='zeros after the last frame, s')
    p.add_argument('--wait-hb', type=float, default=3.0)
    p.add_argument('--loss', type=float, default=1.5,
                   help='the autopilot counts as lost after this long without its HEARTBEAT, s '
                        '(PX4 sends it at 1 Hz: a timeout of 1 s would trip on jitter)')
    p.add_argument('--csv-digits', type=int, default=17)
    p.add_argument('--stale', type=float, default=0.5,
                   help='stale-command failsafe: the timer sends zero once the latest command '
                        'is older than this, s (px4.stale_command_s)')
    p.add_argument('--stall-row', type=int,
                   help='the frames after this row come --stall s late (a loaded machine)')
    p.add_argument('--stall', type=float, default=0.8)
    # planted faults
    p.add_argument('--mask', type=lambda s: int(s, 0), default=0x05C7)
    p.add_argument('--frame', type=int, default=8)
    p.add_argument('--target-system', type=int)
    p.add_argument('--unused-x', type=float, default=0.0)
    p.add_argument('--ulp-row', type=int, help='send this row with vx one float32 ulp up')
    p.add_argument('--drop-row', type=int, help='write this row but never send it')
    p.add_argument('--swap-rows', type=int, help='send rows R and R+1 in swapped order')
    p.add_argument('--stale-row', type=int, help='after this row, send the previous row once')
    p.add_argument('--speed-row', type=int, help='this row at 1.2 m/s (a failed limiter)')
    p.add_argument('--bad-crc-at', type=int, help='corrupt the CRC of the Nth setpoint')
    p.add_argument('--seq-gap-at', type=int, help='skip a sequence number at the Nth message')
    p.add_argument('--pad', type=int, default=0, help='append N zero bytes to every payload')
    p.add_argument('--extra-msgid', type=int, help='also send one message with this id (30)')
    p.add_argument('--hb-type', type=int, default=18)
    p.add_argument('--pause-row', type=int,
                   help='after this row no setpoint for 0.6 s, the next frames 0.6 s late (a silent stream)')
    p.add_argument('--zero-row', type=int,
                   help='right after this row, one zero setpoint while the command is fresh')
    p.add_argument('--no-failsafe', action='store_true',
                   help='the timer repeats the latest command however old it is')
    p.add_argument('--selftest', action='store_true')
    p.add_argument('--cases', help='run the streams listed in this file at once (see above)')
    p.add_argument('--jobs', type=int, default=1000, help='with --cases: at most this many streams at once')
    return p


def planned_rows(a):
    """The commands as steps.csv prints them (doubles), as they go on the wire (float32, with a
    planted one-ulp slip), and the order the frames send them in (a planted swap)."""
    rows = commands(a.frames)
    if a.speed_row is not None:
        v = rows[a.speed_row][:3]
        n = math.sqrt(sum(c * c for c in v)) or 1.0
        rows[a.speed_row] = tuple(c * 1.2 / n for c in v) + (rows[a.speed_row][3],)
    wire = [tuple(f32(c) for c in r) for r in rows]
    if a.ulp_row is not None:
        r = wire[a.ulp_row]
        wire[a.ulp_row] = (next_f32_up(r[0]),) + r[1:]
    order = list(range(a.frames))
    if a.swap_rows is not None:
        k = a.swap_rows
        order[k], order[k + 1] = order[k + 1], order[k]
    return rows, wire, order


ZERO = (0.0, 0.0, 0.0, 0.0)


class Stream:
    """One stand-in session: its own socket, clock, sequence counter and steps.csv. step() does
    what is due at a time and says when the session ended; the caller waits for the socket or
    next_event()."""

    def __init__(self, a, name='fake_sender'):
        self.a = a
        self.name = name
        self.rows, self.wire, self.order = planned_rows(a)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.dest = (a.host, a.port)
        self.target = (1, 1) if a.target_system is None else (a.target_system, 1)
        self.seq = 0
        self.sp = 0  # setpoints sent
        self.msgs = 0  # messages sent
        self.mute_until = 0.0
        self.t0 = time.monotonic()
        self.heard = None  # monotonic time of the autopilot's last HEARTBEAT
        self.next_hb = self.t0
        self.latest = ZERO
        self.latest_t = None  # when the latest command was sent
        self.start = None  # time of frame 0
        self.next_sp = None
        self.frame_i = 0
        self.extra_sent = False
        self.csv = open(a.steps, 'w')
        self.csv.write('t,frame,hover,u_vx,u_vy,u_vz,u_wz,limited\n')
        self.g = f'%.{a.csv_digits}g'

    def send(self, msgid, payload, bad_crc=False):
        a = self.a
        if a.seq_gap_at is not None and self.msgs == a.seq_gap_at:
            self.seq += 1
        self.msgs += 1
        self.sock.sendto(frame(msgid, payload, self.seq, 255, 190, a.pad, bad_crc), self.dest)
        self.seq += 1

    def send_setpoint(self, v):
        a = self.a
        if time.monotonic() < self.mute_until:
            return
        ms = int((time.monotonic() - self.t0) * 1000)
        bad = a.bad_crc_at is not None and self.sp == a.bad_crc_at
        self.sp += 1
        self.send(84, setpoint_payload(ms, v, a.mask, a.frame, self.target, a.unused_x), bad)

    def delay(self, i):
        a = self.a
        d = a.stall if a.stall_row is not None and i > a.stall_row else 0.0
        return d + (0.6 if a.pause_row is not None and i > a.pause_row else 0.0)

    def frame_due(self, i):
        return self.start + i / self.a.fps + self.delay(i)

    def send_frame(self, now):
        """The camera frame self.frame_i: its steps.csv row and its setpoint (or the planted
        fault in their place)."""
        a = self.a
        i = self.frame_i
        k = self.order[i]
        r = self.rows[i]
        self.csv.write(f'{i / a.fps:.6f},{i},{int(r == ZERO)},' + ','.join(self.g % c for c in r) + ',0\n')
        if k != a.drop_row:
            prev = self.latest
            self.latest = self.wire[k]
            self.latest_t = now
            self.send_setpoint(self.latest)
            if a.stale_row is not None and k == a.stale_row:
                self.send_setpoint(prev)
            if a.zero_row is not None and k == a.zero_row:
                self.send_setpoint(ZERO)
            if a.pause_row is not None and k == a.pause_row:
                self.mute_until = now + 0.6
        if a.extra_msgid is not None and not self.extra_sent:
            self.send(a.extra_msgid, bytes(28))
            self.extra_sent = True
        self.frame_i += 1

    def step(self, now):
        """Does what is due at `now`; returns None while running, else the exit status."""
        a = self.a
        if now >= self.next_hb:
            self.send(0, heartbeat_payload(type_=a.hb_type))
            self.next_hb += 1.0 / a.hb_rate
        if self.heard is None and now - self.t0 > a.wait_hb:
            print(f'{self.name}: no HEARTBEAT from the autopilot', file=sys.stderr)
            return 3
        if self.heard is not None and now - self.heard > a.loss:
            print(f'{self.name}: autopilot lost', file=sys.stderr)
            return 4
        if self.heard is not None and self.start is None:
            self.start = now + a.pre
            self.next_sp = now
        if self.start is None:
            return None
        while self.frame_i < a.frames and now >= self.frame_due(self.frame_i):
            self.send_frame(now)
        end = self.frame_due(a.frames)
        if self.frame_i == a.frames and now >= end:
            self.latest = ZERO
            # the zero is held for --post after the last command actually went out (a
            # starved stand-in sends it late), as the program holds it on its own clock
            if now >= max(end, self.latest_t or end) + a.post:
                return 0
        if now >= self.next_sp:
            stale = self.latest_t is not None and now - self.latest_t > a.stale and not a.no_failsafe
            self.send_setpoint(ZERO if stale and self.frame_i < a.frames else self.latest)
            self.next_sp += 1.0 / a.rate
        return None

    def next_event(self):
        events = [self.next_hb]
        if self.next_sp is not None:
            events.append(self.next_sp)
            if self.frame_i < self.a.frames:
                events.append(self.frame_due(self.frame_i))
        return min(events)

    def on_readable(self):
        data = self.sock.recv(2048)
        # the autopilot's HEARTBEAT: msgid 0 at bytes 7..9 of a MAVLink 2 frame
        if len(data) >= 12 and data[0] == 0xFD and data[7:10] == b'\0\0\0':
            self.heard = time.monotonic()

    def close(self):
        self.csv.close()
        self.sock.close()


def run(pending, jobs, on_end):
    """One event loop for the streams: pending is a list of (name, options); at most `jobs` run
    at once, the next starting as one ends. Each does what is due, then the loop sleeps until
    the earliest next event of any or a datagram to any. on_end(stream, status) as each ends."""
    pending = list(pending)
    active = {}
    while active or pending:
        while pending and len(active) < jobs:
            s = Stream(pending[0][1], pending[0][0])
            pending.pop(0)
            active[s.sock] = s
        for s in list(active.values()):
            status = s.step(time.monotonic())
            if status is not None:
                del active[s.sock]
                s.close()
                on_end(s, status)
        if not active:  # all ended at once: start the next ones, if any
            continue
        timeout = max(0.0, min(s.next_event() for s in active.values()) - time.monotonic())
        readable, _, _ = select.select(list(active), [], [], timeout)
        for sock in readable:
            active[sock].on_readable()


def run_cases(p, path, jobs):
    pending = []
    with open(path) as f:
        for line in f:
            words = shlex.split(line)
            if not words:
                continue
            a = p.parse_args(words[1:])
            if a.port is None or a.steps is None:
                p.error(f'{path}: case {words[0]}: --port and --steps are required')
            pending.append((words[0], a))

    def report(s, status):
        print(f'{s.name} {status}', flush=True)
    run(pending, jobs, report)
    return 0


def main():
    p = parser()
    a = p.parse_args()
    if a.selftest:
        return 0 if selftest() else 1
    if a.cases:
        return run_cases(p, a.cases, a.jobs)
    if a.port is None or a.steps is None:
        p.error('--port and --steps are required')
    ended = []
    run([('fake_sender', a)], 1, lambda s, status: ended.append(status))
    return ended[0]


if __name__ == '__main__':
    sys.exit(main())
