#!/usr/bin/env python3
"""Writes the ROS 1 bags that bag_test.cpp reads, with Debian's python3-rosbag: a writer
independent of the C++ reader under test (rosbag_storage). Usage: write_bags.py OUTDIR

Pixel content is a function of (x, y, frame k) that bag_test.cpp computes again:
  mono  M(x, y, k) = (x + 2 y + 7 k) mod 256
  red   R(x, y, k) = (3 x + 11 k) mod 256
  green G(x, y, k) = (5 y + x) mod 256
  blue  B(x, y, k) = (x y + 40 k) mod 256
Stamps: header.stamp = 1700000000 s + k * 33333333 ns, bag (receive) time = stamp +
(5 + 2 k) ms (so a reader that takes the receive time gets other intervals), unless a bag
says otherwise. PNGs are encoded here by hand (zlib), not with OpenCV.
Also: write_bags.py --from-raw RAW_DIR OUT.bag W H FX FY CX CY (see from_raw()).
"""
import os
import struct
import sys
import zlib

try:
    import genpy
    import rosbag
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu
except ImportError as e:  # the test prints this: it fails, it does not skip
    sys.exit("write_bags.py: cannot import the ROS Python packages (%s) with %s: run "
             "scripts/setup.sh (python3-rosbag, python3-sensor-msgs)" % (e, sys.executable))

BASE_S = 1700000000
DT_NS = 33333333


def M(x, y, k): return (x + 2 * y + 7 * k) % 256
def R(x, y, k): return (3 * x + 11 * k) % 256
def G(x, y, k): return (5 * y + x) % 256
def B(x, y, k): return (x * y + 40 * k) % 256


def stamp(k):
    return genpy.Time(BASE_S, 0) + genpy.Duration(0, k * DT_NS)


def received(k):
    return stamp(k) + genpy.Duration(0, (5 + 2 * k) * 1000000)


def pixels(w, h, k, fn, pad=0, fill=0xEE):
    """Rows of fn(x, y, k) -> tuple of bytes per pixel, each row padded with `pad` bytes."""
    out = bytearray()
    for y in range(h):
        for x in range(w):
            out += bytes(fn(x, y, k))
        out += bytes([fill]) * pad
    return bytes(out)


# Byte layouts per encoding, from the channel functions.
LAYOUT = {
    'mono8': lambda x, y, k: (M(x, y, k),),
    'rgb8': lambda x, y, k: (R(x, y, k), G(x, y, k), B(x, y, k)),
    'bgr8': lambda x, y, k: (B(x, y, k), G(x, y, k), R(x, y, k)),
    'rgba8': lambda x, y, k: (R(x, y, k), G(x, y, k), B(x, y, k), 0x7F),
    'bgra8': lambda x, y, k: (B(x, y, k), G(x, y, k), R(x, y, k), 0x7F),
}
BPP = {'mono8': 1, 'rgb8': 3, 'bgr8': 3, 'rgba8': 4, 'bgra8': 4, 'mono16': 2,
       'yuv422': 2, 'yuv422_yuy2': 2}


def image(k, w, h, encoding, pad=0, data=None, header_stamp=None, big_endian=0):
    msg = Image()
    msg.header.stamp = stamp(k) if header_stamp is None else header_stamp
    msg.header.frame_id = 'camera'
    msg.height, msg.width, msg.encoding = h, w, encoding
    msg.is_bigendian = big_endian
    msg.step = w * BPP.get(encoding, 1) + pad
    if data is None:
        data = pixels(w, h, k, LAYOUT[encoding], pad)
    msg.data = data
    return msg


def mono16(w, h, k, big_endian):
    """M in the high byte, noise in the low byte (the reader keeps the high byte: >> 8)."""
    def px(x, y, k):
        v = M(x, y, k) * 256 + (13 * x + 7 * y + 1) % 256
        return struct.pack('>H' if big_endian else '<H', v)
    return image(k, w, h, 'mono16', data=pixels(w, h, k, px), big_endian=big_endian)


def yuv(w, h, k, encoding):
    """Y = M; U and V vary (they carry no luma). UYVY for yuv422, YUYV for yuv422_yuy2."""
    out = bytearray()
    for y in range(h):
        for x in range(0, w, 2):
            y0, y1 = M(x, y, k), M(x + 1, y, k)
            u, v = (x * 9 + 1) % 256, (y * 17 + 3) % 256
            out += bytes([u, y0, v, y1] if encoding == 'yuv422' else [y0, u, y1, v])
    return image(k, w, h, encoding, data=bytes(out))


def png(w, h, k, colour):
    """A PNG file's bytes: 8-bit grey (colour type 0, M) or RGB (type 2, R G B)."""
    fn = (lambda x, y, k: (R(x, y, k), G(x, y, k), B(x, y, k))) if colour else \
        (lambda x, y, k: (M(x, y, k),))
    raw = bytearray()
    for y in range(h):
        raw.append(0)  # filter: none
        for x in range(w):
            raw += bytes(fn(x, y, k))

    def chunk(tag, data):
        return (struct.pack('>I', len(data)) + tag + data +
                struct.pack('>I', zlib.crc32(tag + data) & 0xFFFFFFFF))
    ihdr = struct.pack('>IIBBBBB', w, h, 8, 2 if colour else 0, 0, 0, 0)
    return (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', ihdr) + chunk(b'IDAT', zlib.compress(bytes(raw)))
            + chunk(b'IEND', b''))


def compressed(k, data, fmt='png'):
    msg = CompressedImage()
    msg.header.stamp = stamp(k)
    msg.header.frame_id = 'camera'
    msg.format = fmt
    msg.data = data
    return msg


def camera_info(w, h, fx, fy, cx, cy):
    msg = CameraInfo()
    msg.header.stamp = stamp(0)
    msg.width, msg.height = w, h
    msg.distortion_model = 'plumb_bob'
    msg.D = [-0.25, 0.1, 0.001, -0.002, 0.0]  # not applied by the reader (see bag_source.cpp)
    msg.K = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.P = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def imu(k):
    msg = Imu()
    msg.header.stamp = stamp(k)
    msg.linear_acceleration.z = 9.81
    return msg


def write(outdir, name, messages, **kw):
    """messages: (topic, msg, receive time) in bag order."""
    with rosbag.Bag(os.path.join(outdir, name), 'w', **kw) as bag:
        for topic, msg, t in messages:
            bag.write(topic, msg, t=t)


def main(outdir):
    os.makedirs(outdir, exist_ok=True)

    # mono8, 64x48, 5 frames with camera_info (and a later, different one: the first
    # counts) and an IMU topic between the frames; small chunks, so the bag has several.
    w, h = 64, 48
    msgs = [('/cam/camera_info', camera_info(w, h, 500.5, 501.25, 31.5, 23.75), received(0))]
    for k in range(5):
        msgs.append(('/cam/image_raw', image(k, w, h, 'mono8'), received(k)))
        msgs.append(('/imu', imu(k), received(k)))
    msgs.append(('/cam/camera_info', camera_info(w, h, 900.0, 900.0, 1.0, 1.0), received(4)))
    write(outdir, 'mono8.bag', msgs, chunk_threshold=4096)
    # The same frames, compressed chunks, no camera_info.
    frames = [('/cam/image_raw', image(k, w, h, 'mono8'), received(k)) for k in range(5)]
    write(outdir, 'mono8_bz2.bag', frames, compression=rosbag.Compression.BZ2)
    write(outdir, 'mono8_lz4.bag', frames, compression=rosbag.Compression.LZ4)
    # One bz2 chunk per message (the test garbles one chunk's compressed bytes).
    write(outdir, 'mono8_chunks_bz2.bag', frames, compression=rosbag.Compression.BZ2,
          chunk_threshold=1)

    # header.stamp zero: the receive time is the timestamp.
    write(outdir, 'zero_stamp.bag',
          [('/cam/image_raw', image(k, 16, 12, 'mono8', header_stamp=genpy.Time(0, 0)),
            genpy.Time(100, 0) + genpy.Duration(0, k * 50000000)) for k in range(3)])

    # Every encoding on one topic, 8x6, frame k = position in this list.
    w, h = 8, 6
    enc = [
        image(0, w, h, 'mono8'),
        image(1, w, h, 'rgb8'),
        image(2, w, h, 'bgr8'),
        image(3, w, h, 'rgba8'),
        image(4, w, h, 'bgra8'),
        mono16(w, h, 5, big_endian=0),
        mono16(w, h, 6, big_endian=1),
        yuv(w, h, 7, 'yuv422'),
        yuv(w, h, 8, 'yuv422_yuy2'),
        image(9, w, h, '32FC1', data=bytes(w * h * 4)),             # skipped: encoding
        image(10, w, h, 'rgb8', pad=5),                             # padded rows
        image(11, w, h, 'mono8', data=bytes(w * h - 1)),            # skipped: short data
        image(12, w, h, 'mono8'),
    ]
    enc[9].step = w * 4
    write(outdir, 'encodings.bag', [('/camera/image', m, received(k)) for k, m in enumerate(enc)])

    # CompressedImage PNGs on an image_transport topic, with the camera's camera_info and
    # another camera's (so only the namespace tells which is which).
    w, h = 24, 16
    write(outdir, 'compressed.bag', [
        ('/cam/camera_info', camera_info(w, h, 300.0, 310.0, 12.0, 8.0), received(0)),
        ('/other/camera_info', camera_info(w, h, 999.0, 999.0, 1.0, 1.0), received(0)),
        ('/cam/image_raw/compressed', compressed(0, png(w, h, 0, False)), received(0)),
        ('/cam/image_raw/compressed', compressed(1, png(w, h, 1, True)), received(1)),
        ('/cam/image_raw/compressed', compressed(2, b'\x89PNG\r\n\x1a\n' + bytes(range(200))),
         received(2)),  # corrupt: a PNG signature, then junk
        ('/cam/image_raw/compressed', compressed(3, b''), received(3)),  # empty
        ('/cam/image_raw/compressed', compressed(4, png(w, h, 4, False)), received(4)),
    ])

    # Nothing but malformed frames (data shorter than the image), with a camera_info.
    w, h = 16, 12
    write(outdir, 'all_malformed.bag',
          [('/cam/camera_info', camera_info(w, h, 40.0, 40.0, 8.0, 6.0), received(0))] +
          [('/cam/image_raw', image(k, w, h, 'mono8', data=bytes(w * h - 1)), received(k))
           for k in range(3)])

    # Two image topics; an Image topic whose camera_info is elsewhere (the only one).
    write(outdir, 'two_topics.bag', [
        ('/left/image_raw', image(0, 8, 6, 'mono8'), received(0)),
        ('/right/image_raw/compressed', compressed(0, png(8, 6, 0, False)), received(0)),
        ('/left/image_raw', image(1, 8, 6, 'mono8'), received(1)),
        ('/right/image_raw/compressed', compressed(1, png(8, 6, 1, False)), received(1)),
        ('/right/image_raw/compressed', compressed(2, png(8, 6, 2, False)), received(2)),
        ('/stereo/info', camera_info(8, 6, 40.0, 41.0, 3.5, 2.5), received(2)),
    ])

    # No image topic at all.
    write(outdir, 'no_image.bag', [('/imu', imu(k), received(k)) for k in range(4)] +
          [('/cam/camera_info', camera_info(8, 6, 40.0, 40.0, 4.0, 3.0), received(4))])
    write(outdir, 'empty.bag', [])

    # A frame of another size: the third.
    write(outdir, 'mixed_sizes.bag', [
        ('/cam/image_raw', image(0, 16, 12, 'mono8'), received(0)),
        ('/cam/image_raw', image(1, 16, 12, 'mono8'), received(1)),
        ('/cam/image_raw', image(2, 20, 12, 'mono8'), received(2)),
    ])

    # Colour, the same pixels as rgb8 and as bgr8 on two topics (compared with PNG files).
    w, h = 40, 30
    write(outdir, 'colour.bag',
          [(topic, image(k, w, h, e), received(k)) for k in range(3)
           for topic, e in (('/rgb/image', 'rgb8'), ('/bgr/image', 'bgr8'))])


def from_raw(raw_dir, out_bag, w, h, fx, fy, cx, cy):
    """A mono8 bag of the frames in RAW_DIR (frame_NNN.raw: w*h grey bytes each, in name
    order; times.txt: one time per frame, s) on /cam/image_raw, with /cam/camera_info."""
    names = sorted(n for n in os.listdir(raw_dir) if n.endswith('.raw'))
    with open(os.path.join(raw_dir, 'times.txt')) as f:
        times = [float(l) for l in f if l.strip()]
    if len(times) != len(names):
        sys.exit('write_bags.py: %d times for %d frames' % (len(times), len(names)))
    msgs = [('/cam/camera_info', camera_info(w, h, fx, fy, cx, cy), genpy.Time(BASE_S, 0))]
    for k, (name, t) in enumerate(zip(names, times)):
        with open(os.path.join(raw_dir, name), 'rb') as f:
            data = f.read()
        st = genpy.Time(BASE_S, 0) + genpy.Duration.from_sec(t)
        msgs.append(('/cam/image_raw', image(k, w, h, 'mono8', data=data, header_stamp=st), st))
    with rosbag.Bag(out_bag, 'w') as bag:
        for topic, msg, t in msgs:
            bag.write(topic, msg, t=t)


if __name__ == '__main__':
    if len(sys.argv) == 10 and sys.argv[1] == '--from-raw':
        a = sys.argv
        from_raw(a[2], a[3], int(a[4]), int(a[5]), float(a[6]), float(a[7]), float(a[8]),
                 float(a[9]))
        sys.exit(0)
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
