#!/usr/bin/env python3
"""Writes the MCAP fixtures that sharpy-io's tests read: RGB-D recordings made by a different MCAP
implementation (the Python `mcap` package and its protobuf / ROS 2 support), so the Rust reader is
checked against files it did not write itself.

    python3 -m pip install mcap mcap-protobuf-support mcap-ros2-support foxglove-schemas-protobuf
    python3 tools/make_mcap_fixture.py            # writes tests/fixtures/mcap/*.mcap

Both files hold 3 frames of 32x24 pixels with the same deterministic content, which the Rust test
recomputes (keep `color_px` / `depth_mm` in sync with io/tests/mcap_fixtures.rs):
  colour(x, y, i) = ((8x + 40i) % 256, (10y) % 256, (3(x + y) + i) % 256)
  depth(x, y, i)  = 500 + 10x + y + 100i  (mm)
  intrinsics      = fx 30, fy 31, cx 15.5, cy 11.5, 32 x 24
Frame i's colour is stamped at i * 33.333333 ms, its depth 5 ms later (pairing by nearest time).

- foxglove_protobuf.mcap: foxglove.RawImage (rgb8 colour, 16UC1 depth) + foxglove.CameraCalibration,
  protobuf, calibration once before the first image, zstd chunks of ~4 KiB (about one frame per
  chunk, for the truncation test).
- ros2_cdr.mcap: sensor_msgs/msg/Image (bgr8 colour, 32FC1 depth in metres) +
  sensor_msgs/msg/CameraInfo (published once, after the first images), CDR, lz4 chunks, plus an
  unrelated std_msgs/msg/String channel that the reader must ignore.
"""

import pathlib
import struct

from mcap.writer import CompressionType
from mcap_protobuf.writer import Writer as ProtoWriter
from mcap_ros2.writer import Writer as Ros2Writer
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

W, H, FRAMES = 32, 24, 3
FX, FY, CX, CY = 30.0, 31.0, 15.5, 11.5
PERIOD_NS = 33_333_333
DEPTH_DELAY_NS = 5_000_000
OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "fixtures" / "mcap"


def color_px(x, y, i):
    return ((8 * x + 40 * i) % 256, (10 * y) % 256, (3 * (x + y) + i) % 256)


def depth_mm(x, y, i):
    return 500 + 10 * x + y + 100 * i


def rgb_bytes(i, order="rgb"):
    out = bytearray()
    for y in range(H):
        for x in range(W):
            r, g, b = color_px(x, y, i)
            out += bytes((r, g, b) if order == "rgb" else (b, g, r))
    return bytes(out)


def depth_u16(i):
    return b"".join(struct.pack("<H", depth_mm(x, y, i)) for y in range(H) for x in range(W))


def depth_f32(i):
    return b"".join(struct.pack("<f", depth_mm(x, y, i) / 1000.0) for y in range(H) for x in range(W))


def stamp(msg_ts, ns):
    msg_ts.seconds = ns // 1_000_000_000
    msg_ts.nanos = ns % 1_000_000_000


def foxglove_file(path):
    with open(path, "wb") as f:
        w = ProtoWriter(f, chunk_size=4096, compression=CompressionType.ZSTD)
        for i in range(FRAMES):
            t = i * PERIOD_NS
            if i == 0:
                cal = CameraCalibration(frame_id="cam", width=W, height=H, distortion_model="plumb_bob")
                stamp(cal.timestamp, t)
                cal.D.extend([0.0] * 5)
                cal.K.extend([FX, 0, CX, 0, FY, CY, 0, 0, 1])
                cal.R.extend([1, 0, 0, 0, 1, 0, 0, 0, 1])
                cal.P.extend([FX, 0, CX, 0, 0, FY, CY, 0, 0, 0, 1, 0])
                w.write_message("/cam/calibration", cal, log_time=t, publish_time=t)
            img = RawImage(frame_id="cam", width=W, height=H, encoding="rgb8", step=3 * W, data=rgb_bytes(i))
            stamp(img.timestamp, t)
            w.write_message("/cam/color", img, log_time=t, publish_time=t)
            td = t + DEPTH_DELAY_NS
            dep = RawImage(frame_id="cam", width=W, height=H, encoding="16UC1", step=2 * W, data=depth_u16(i))
            stamp(dep.timestamp, td)
            w.write_message("/cam/depth", dep, log_time=td, publish_time=td)
        w.finish()


IMAGE_MSGDEF = """std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

CAMERA_INFO_MSGDEF = """std_msgs/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
sensor_msgs/RegionOfInterest roi
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: sensor_msgs/RegionOfInterest
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
"""

STRING_MSGDEF = "string data\n"


def header(ns):
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": "cam"}


def ros2_file(path):
    with open(path, "wb") as f:
        w = Ros2Writer(f, chunk_size=4096, compression=CompressionType.LZ4)
        image = w.register_msgdef("sensor_msgs/msg/Image", IMAGE_MSGDEF)
        info = w.register_msgdef("sensor_msgs/msg/CameraInfo", CAMERA_INFO_MSGDEF)
        text = w.register_msgdef("std_msgs/msg/String", STRING_MSGDEF)
        for i in range(FRAMES):
            t = i * PERIOD_NS
            w.write_message("/chatter", text, {"data": f"frame {i}"}, log_time=t, publish_time=t)
            color = {"header": header(t), "height": H, "width": W, "encoding": "bgr8",
                     "is_bigendian": 0, "step": 3 * W, "data": rgb_bytes(i, "bgr")}
            w.write_message("/camera/image_raw", image, color, log_time=t, publish_time=t)
            td = t + DEPTH_DELAY_NS
            depth = {"header": header(td), "height": H, "width": W, "encoding": "32FC1",
                     "is_bigendian": 0, "step": 4 * W, "data": depth_f32(i)}
            w.write_message("/camera/depth/image_raw", image, depth, log_time=td, publish_time=td)
            if i == 0:
                cam = {"header": header(td), "height": H, "width": W, "distortion_model": "plumb_bob",
                       "d": [0.0] * 5, "k": [FX, 0.0, CX, 0.0, FY, CY, 0.0, 0.0, 1.0],
                       "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                       "p": [FX, 0.0, CX, 0.0, 0.0, FY, CY, 0.0, 0.0, 0.0, 1.0, 0.0],
                       "binning_x": 0, "binning_y": 0,
                       "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
                w.write_message("/camera/camera_info", info, cam, log_time=td, publish_time=td)
        w.finish()


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    foxglove_file(OUT / "foxglove_protobuf.mcap")
    ros2_file(OUT / "ros2_cdr.mcap")
    for p in sorted(OUT.glob("*.mcap")):
        print(f"{p.relative_to(OUT.parent.parent.parent)}: {p.stat().st_size} bytes")


if __name__ == "__main__":
    main()
