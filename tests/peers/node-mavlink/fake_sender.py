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
"""
import argparse
import math
import select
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


def main():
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
    a = p.parse_args()
    if a.selftest:
        return 0 if selftest() else 1
    if a.port is None or a.steps is None:
        p.error('--port and --steps are required')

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

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    dest = (a.host, a.port)
    target = (1, 1) if a.target_system is None else (a.target_system, 1)
    state = {'seq': 0, 'sp': 0, 'msgs': 0}
    t0 = time.monotonic()

    def send(msgid, payload, bad_crc=False):
        if a.seq_gap_at is not None and state['msgs'] == a.seq_gap_at:
            state['seq'] += 1
        state['msgs'] += 1
        sock.sendto(frame(msgid, payload, state['seq'], 255, 190, a.pad, bad_crc),
                    dest)
        state['seq'] += 1

    def send_setpoint(v):
        if time.monotonic() < state.get('mute_until', 0.0):
            return
        ms = int((time.monotonic() - t0) * 1000)
        bad = a.bad_crc_at is not None and state['sp'] == a.bad_crc_at
        state['sp'] += 1
        send(84, setpoint_payload(ms, v, a.mask, a.frame, target, a.unused_x), bad)

    def send_heartbeat():
        send(0, heartbeat_payload(type_=a.hb_type))

    heard = None  # monotonic time of the autopilot's last HEARTBEAT
    next_hb = time.monotonic()
    zero = (0.0, 0.0, 0.0, 0.0)
    latest = zero
    latest_t = None  # when the latest command was sent
    start = None  # time of frame 0

    def delay(i):
        d = a.stall if a.stall_row is not None and i > a.stall_row else 0.0
        return d + (0.6 if a.pause_row is not None and i > a.pause_row else 0.0)
    next_sp = None
    frame_i = 0
    csv = open(a.steps, 'w')
    csv.write('t,frame,hover,u_vx,u_vy,u_vz,u_wz,limited\n')
    g = f'%.{a.csv_digits}g'
    extra_sent = False
    while True:
        now = time.monotonic()
        if now >= next_hb:
            send_heartbeat()
            next_hb += 1.0 / a.hb_rate
        if heard is None and now - t0 > a.wait_hb:
            print('fake_sender: no HEARTBEAT from the autopilot', file=sys.stderr)
            return 3
        if heard is not None and now - heard > a.loss:
            print('fake_sender: autopilot lost', file=sys.stderr)
            return 4
        if heard is not None and start is None:
            start = now + a.pre
            next_sp = now
        if start is not None:
            while frame_i < a.frames and now >= start + frame_i / a.fps + delay(frame_i):
                k = order[frame_i]
                r = rows[frame_i]
                csv.write(f'{frame_i / a.fps:.6f},{frame_i},{int(r == zero)},'
                          + ','.join(g % c for c in r) + ',0\n')
                if k != a.drop_row:
                    prev = latest
                    latest = wire[k]
                    latest_t = now
                    send_setpoint(latest)
                    if a.stale_row is not None and k == a.stale_row:
                        send_setpoint(prev)
                    if a.zero_row is not None and k == a.zero_row:
                        send_setpoint(zero)
                    if a.pause_row is not None and k == a.pause_row:
                        state['mute_until'] = now + 0.6
                if a.extra_msgid is not None and not extra_sent:
                    send(a.extra_msgid, bytes(28))
                    extra_sent = True
                frame_i += 1
            end = start + a.frames / a.fps + delay(a.frames)
            if frame_i == a.frames and now >= end:
                latest = zero
                # the zero is held for --post after the last command actually went out (a
                # starved stand-in sends it late), as the program holds it on its own clock
                if now >= max(end, latest_t or end) + a.post:
                    break
            if now >= next_sp:
                stale = latest_t is not None and now - latest_t > a.stale and not a.no_failsafe
                send_setpoint(zero if stale and frame_i < a.frames else latest)
                next_sp += 1.0 / a.rate
        # wait for the next event or a reply
        events = [next_hb]
        if next_sp is not None:
            events.append(next_sp)
            if frame_i < a.frames:
                events.append(start + frame_i / a.fps + delay(frame_i))
        timeout = max(0.0, min(events) - time.monotonic())
        r, _, _ = select.select([sock], [], [], timeout)
        if r:
            data = sock.recv(2048)
            # the autopilot's HEARTBEAT: msgid 0 at bytes 7..9 of a MAVLink 2 frame
            if len(data) >= 12 and data[0] == 0xFD and data[7:10] == b'\0\0\0':
                heard = time.monotonic()
    csv.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
