#!/usr/bin/env python3
"""Writes a RealSense-layout ROS 1 bag from a two-camera synthetic export, with the `rosbags`
package (a bag writer no one here wrote): what the `realsense_bag` source is tested against.

The export comes from `sharpy synth export --depth-camera RIG.json --out DIR ...`: colour/N.png
(the colour camera), depth_camera/N.png (the depth camera's own depth, in its units) and
depth_camera.json (both cameras, the depth -> colour extrinsic, the depth unit). The bag follows
librealsense's writer (src/media/ros/ros_file_format.h, ros_writer.cpp):

  /file_version                                        std_msgs/UInt32 (3)
  /device_0/info, /device_0/sensor_<s>/info           diagnostic_msgs/KeyValue
  /device_0/sensor_0/option/Depth_Units/value          std_msgs/Float32 (metres per unit)
  /device_0/sensor_<s>/<Stream>_0/info/camera_info     sensor_msgs/CameraInfo
  /device_0/sensor_<s>/<Stream>_0/image/data           sensor_msgs/Image (mono16 / rgb8)
  /device_0/sensor_<s>/<Stream>_0/image/metadata       diagnostic_msgs/KeyValue
  /device_0/sensor_<s>/<Stream>_0/tf/0                 geometry_msgs/Transform (reference -> stream)

The depth stream is the extrinsics' reference (identity); the colour stream's tf is depth ->
colour. Each stream's tf is written after its first image, as librealsense does; colour is
stamped 3 ms after its depth partner. Chunks are LZ4-compressed (the Viewer's default).

  python -m venv /tmp/bagvenv && /tmp/bagvenv/bin/pip install rosbags numpy pillow
  /tmp/bagvenv/bin/python tools/make_realsense_bag.py EXPORT_DIR OUT.bag [--compression lz4|bz2|none]
"""

import argparse
import json
import math
from pathlib import Path

import numpy as np
from PIL import Image
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

DEPTH = "/device_0/sensor_0/Depth_0"
COLOR = "/device_0/sensor_1/Color_0"
FRAME_NS = 33_333_333
COLOR_LAG_NS = 3_000_000


def rotation_to_quaternion(r):
    """[x, y, z, w] of a row-major rotation matrix (Shepperd's method)."""
    m = np.asarray(r, dtype=float)
    tr = m.trace()
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
    q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
    q[i] = s / 4
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    return q


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("export", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--compression", choices=["lz4", "bz2", "none"], default="lz4")
    args = ap.parse_args()

    rig = json.loads((args.export / "depth_camera.json").read_text())
    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]

    def header(ns, seq=0, frame_id=""):
        return Header(seq=seq, stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame_id)

    def camera_info(cam, model):
        k = np.array([cam["fx"], 0, cam["cx"], 0, cam["fy"], cam["cy"], 0, 0, 1], dtype=np.float64)
        p = np.array([cam["fx"], 0, cam["cx"], 0, 0, cam["fy"], cam["cy"], 0, 0, 0, 1, 0], dtype=np.float64)
        roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        return T["sensor_msgs/msg/CameraInfo"](
            header=header(0), height=cam["height"], width=cam["width"], distortion_model=model,
            D=np.zeros(5), K=k, R=np.eye(3).reshape(9), P=p, binning_x=0, binning_y=0, roi=roi)

    def transform(t, q):
        V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        return T["geometry_msgs/msg/Transform"](translation=V(x=t[0], y=t[1], z=t[2]), rotation=Q(x=q[0], y=q[1], z=q[2], w=q[3]))

    def image(ns, seq, arr, encoding):
        h, w = arr.shape[:2]
        data = np.ascontiguousarray(arr).view(np.uint8).reshape(-1)
        return T["sensor_msgs/msg/Image"](header=header(ns, seq), height=h, width=w, encoding=encoding,
                                          is_bigendian=0, step=data.size // h, data=data)

    def kv(key, value):
        return T["diagnostic_msgs/msg/KeyValue"](key=key, value=value)

    writer = Writer(args.out)
    if args.compression != "none":
        writer.set_compression(getattr(Writer.CompressionFormat, args.compression.upper()))
    # Small chunks, so that the bag has several (a chunk per frame or so).
    writer.chunk_threshold = 256 << 10
    conns = {}

    def write(topic, msgtype, ns, msg):
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
        writer.write(conns[topic], ns, ts.serialize_ros1(msg, msgtype))

    writer.open()
    try:
        write("/file_version", "std_msgs/msg/UInt32", 0, T["std_msgs/msg/UInt32"](data=3))
        write("/device_0/info", "diagnostic_msgs/msg/KeyValue", 0, kv("Name", "sharpy synthetic two-camera rig"))
        write("/device_0/sensor_0/info", "diagnostic_msgs/msg/KeyValue", 0, kv("Name", "Stereo Module"))
        write("/device_0/sensor_1/info", "diagnostic_msgs/msg/KeyValue", 0, kv("Name", "RGB Camera"))
        write("/device_0/sensor_0/option/Depth_Units/value", "std_msgs/msg/Float32", 0,
              T["std_msgs/msg/Float32"](data=rig["depth_unit_m"]))
        write("/device_0/sensor_0/option/Depth_Units/description", "std_msgs/msg/String", 0,
              T["std_msgs/msg/String"](data="Number of meters represented by a single depth unit"))
        write(f"{DEPTH}/info/camera_info", "sensor_msgs/msg/CameraInfo", 0, camera_info(rig["depth"], "Brown Conrady"))
        write(f"{COLOR}/info/camera_info", "sensor_msgs/msg/CameraInfo", 0, camera_info(rig["color"], "Inverse Brown Conrady"))
        q = rotation_to_quaternion(rig["depth_to_color"]["rotation"])
        t = rig["depth_to_color"]["translation"]
        frames = sorted((args.export / "depth_camera").glob("*.png"))
        if not frames:
            raise SystemExit(f"{args.export}/depth_camera/ has no frames: export with --depth-camera")
        start = 1_700_000_000 * 1_000_000_000
        for i, depth_png in enumerate(frames):
            n = int(depth_png.stem)
            depth = np.array(Image.open(depth_png)).astype("<u2")
            color = np.array(Image.open(args.export / "color" / depth_png.name).convert("RGB"))
            td = start + n * FRAME_NS
            tc = td + COLOR_LAG_NS
            write(f"{DEPTH}/image/data", "sensor_msgs/msg/Image", td, image(td, n, depth, "mono16"))
            write(f"{DEPTH}/image/metadata", "diagnostic_msgs/msg/KeyValue", td, kv("Frame number", str(n)))
            if i == 0:
                write(f"{DEPTH}/tf/0", "geometry_msgs/msg/Transform", 0, transform([0, 0, 0], [0, 0, 0, 1]))
            write(f"{COLOR}/image/data", "sensor_msgs/msg/Image", tc, image(tc, n, color, "rgb8"))
            write(f"{COLOR}/image/metadata", "diagnostic_msgs/msg/KeyValue", tc, kv("Frame number", str(n)))
            if i == 0:
                write(f"{COLOR}/tf/0", "geometry_msgs/msg/Transform", 0, transform(t, q))
    finally:
        writer.close()
    print(f"wrote {args.out}: {len(frames)} frames, {args.out.stat().st_size} bytes, {args.compression} chunks")


if __name__ == "__main__":
    main()
