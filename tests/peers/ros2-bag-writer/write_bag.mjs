// Writes ROS 2 bags for the replay tests with independent code: MCAP through @mcap/core
// (zstd through @foxglove/wasm-zstd, lz4 frames through lz4js), CDR through
// @foxglove/rosmsg2-serialization from the ROS 2 message definitions below.
//
//   node write_bag.mjs JOB.json
//
// JOB.json: one JOB, or a list of them written one after the other (one node process for
// every bag of a test run: node's start and the zstd module's load are most of a small
// bag's cost).
// JOB: { "frames": DIR (frame_NNN.raw grey bytes, or frame_NNN.png with "encoding": "png",
//        and times.txt, s), "width", "height", "encoding": "mono8" | "rgb8" | "bgr8" | "png",
//        "camera": { "k": [fx, fy, cx, cy], "model": "plumb_bob", "d": [...] } (optional),
//        "out": FILE.mcap, "compression": "" | "zstd" | "lz4", "summary": true | false,
//        "chunk_size": bytes, "dump": DIR (optional: also each message's CDR bytes as
//        DIR/NNNN.cdr and DIR/messages.json, for the sqlite3 writer) }
import { McapWriter } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageWriter } from "@foxglove/rosmsg2-serialization";
import * as zstd from "@foxglove/wasm-zstd";
import lz4 from "lz4js";
import fs from "node:fs";
import path from "node:path";

const TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const SEP = "================================================================================\n";
const DEFS = {
  "sensor_msgs/msg/Image":
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n" +
    "uint32 step\nuint8[] data\n" + SEP + HEADER + SEP + TIME,
  "sensor_msgs/msg/CompressedImage":
    "std_msgs/Header header\nstring format\nuint8[] data\n" + SEP + HEADER + SEP + TIME,
  "sensor_msgs/msg/CameraInfo":
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n" +
    "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n" +
    "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n" + SEP + HEADER + SEP + TIME + SEP +
    "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n" +
    "uint32 width\nbool do_rectify\n",
  "sensor_msgs/msg/Imu":
    "std_msgs/Header header\nfloat64 angular_velocity_z\n" + SEP + HEADER + SEP + TIME,
};

// Every frame's time from 1700000000 s, to the nanosecond.
const stampOf = (t) => {
  const ns = BigInt(Math.round(Number(t) * 1e9)) + 1700000000n * 1000000000n;
  return { ns, sec: Number(ns / 1000000000n), nanosec: Number(ns % 1000000000n) };
};

function pixels(job, k) {
  const name = `frame_${String(k).padStart(3, "0")}.${job.encoding === "png" ? "png" : "raw"}`;
  const bytes = fs.readFileSync(path.join(job.frames, name));
  if (job.encoding === "png" || job.encoding === "mono8") return bytes;
  const rgb = Buffer.alloc(bytes.length * 3);  // grey as colour: R = G = B
  for (let i = 0; i < bytes.length; ++i) rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = bytes[i];
  return rgb;
}

const compressors = {
  "": undefined,
  zstd: (data) => ({ compression: "zstd", compressedData: zstd.compress(data, 3) }),
  lz4: (data) => ({ compression: "lz4", compressedData: lz4.compress(data) }),
};

// An MCAP writer on job.out, with the summary section's parts as job.summary says.
function openWriter(job, out) {
  let position = 0n;
  const writable = {
    position: () => position,
    write: async (buf) => {
      fs.writeSync(out, buf);
      position += BigInt(buf.byteLength);
    },
  };
  const summary = job.summary !== false;
  return new McapWriter({
    writable,
    useChunks: true,
    chunkSize: job.chunk_size ?? 1024 * 1024,
    compressChunk: compressors[job.compression],
    useStatistics: summary,
    useSummaryOffsets: summary,
    useChunkIndex: summary,
    useMessageIndex: summary,
    repeatSchemas: summary,
    repeatChannels: summary,
    useAttachmentIndex: summary,
    useMetadataIndex: summary,
  });
}

// put(topic, type, stamp, msg): the message serialised to CDR and added to `writer` (its
// schema and channel registered on first use), and dumped when job.dump says so; `dump`
// lists the dumped messages.
function messageLog(job, writer) {
  const channels = {};
  const serializers = {};
  async function channel(topic, type) {
    if (channels[topic] !== undefined) return channels[topic];
    const schemaId = await writer.registerSchema({
      name: type,
      encoding: "ros2msg",
      data: new TextEncoder().encode(DEFS[type]),
    });
    serializers[type] = new MessageWriter(parse(DEFS[type], { ros2: true }));
    channels[topic] = await writer.registerChannel({
      topic,
      schemaId,
      messageEncoding: "cdr",
      metadata: new Map(),
    });
    return channels[topic];
  }
  const dump = [];
  let sequence = 0;
  async function put(topic, type, stamp, msg) {
    const id = await channel(topic, type);
    const bytes = serializers[type].writeMessage(msg);
    await writer.addMessage({ channelId: id, sequence: sequence++, logTime: stamp.ns,
                              publishTime: stamp.ns, data: bytes });
    if (job.dump) {
      const file = `${String(dump.length).padStart(4, "0")}.cdr`;
      fs.writeFileSync(path.join(job.dump, file), bytes);
      dump.push({ topic, type, t_ns: stamp.ns.toString(), file });
    }
  }
  return { put, dump };
}

const header = (stamp) => ({ stamp: { sec: stamp.sec, nanosec: stamp.nanosec }, frame_id: "cam" });

function cameraInfo(job, stamp) {
  const [fx, fy, cx, cy] = job.camera.k;
  return {
    header: header(stamp), height: job.height, width: job.width,
    distortion_model: job.camera.model ?? "plumb_bob", d: job.camera.d ?? [0, 0, 0, 0, 0],
    k: [fx, 0, cx, 0, fy, cy, 0, 0, 1], r: [1, 0, 0, 0, 1, 0, 0, 0, 1],
    p: [fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0], binning_x: 0, binning_y: 0,
    roi: { x_offset: 0, y_offset: 0, height: 0, width: 0, do_rectify: false },
  };
}

async function writeBag(job) {
  const times = fs.readFileSync(path.join(job.frames, "times.txt"), "utf8").trim().split(/\s+/);
  const out = fs.openSync(job.out, "w");
  const writer = openWriter(job, out);
  await writer.start({ profile: "ros2", library: "tcmpc replay test (@mcap/core)" });
  const { put, dump } = messageLog(job, writer);
  if (job.dump) fs.mkdirSync(job.dump, { recursive: true });
  const image = job.encoding === "png" ? "/cam/image_raw/compressed" : "/cam/image_raw";
  for (let k = 0; k < times.length; ++k) {
    const stamp = stampOf(times[k]);
    if (job.camera && k === 0)
      await put("/cam/camera_info", "sensor_msgs/msg/CameraInfo", stamp, cameraInfo(job, stamp));
    // Another sensor between the frames: the reader must pass it by.
    await put("/imu", "sensor_msgs/msg/Imu", stamp, { header: header(stamp), angular_velocity_z: k });
    const data = pixels(job, k);
    if (job.encoding === "png") {
      await put(image, "sensor_msgs/msg/CompressedImage", stamp,
                { header: header(stamp), format: "png", data });
    } else {
      const bpp = job.encoding === "mono8" ? 1 : 3;
      await put(image, "sensor_msgs/msg/Image", stamp, {
        header: header(stamp), height: job.height, width: job.width, encoding: job.encoding,
        is_bigendian: 0, step: job.width * bpp, data,
      });
    }
  }
  await writer.end();
  fs.closeSync(out);
  if (job.dump) fs.writeFileSync(path.join(job.dump, "messages.json"), JSON.stringify(dump));
}

const jobs = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
await zstd.isLoaded;
for (const job of Array.isArray(jobs) ? jobs : [jobs]) await writeBag(job);
