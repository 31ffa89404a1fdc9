#!/usr/bin/env python3
"""Writes a ROS 2 bag (MCAP storage) whose depth is the depth camera's own, as the realsense-ros
wrapper publishes it without `align_depth`, from a two-camera synthetic export, with the `rosbags`
package: what the `mcap_reader` source's own-camera registration is tested against.

The export comes from `sharpy synth export --depth-camera RIG.json --out DIR ...` (see
tools/make_realsense_bag.py). Topics, as the wrapper names them:

  /camera/camera/color/image_raw       sensor_msgs/msg/Image rgb8, frame camera_color_optical_frame
  /camera/camera/color/camera_info     sensor_msgs/msg/CameraInfo
  /camera/camera/depth/image_rect_raw  sensor_msgs/msg/Image 16UC1 (mm), frame camera_depth_optical_frame
  /camera/camera/depth/camera_info     sensor_msgs/msg/CameraInfo
  /tf_static                           tf2_msgs/msg/TFMessage: camera_link -> camera_{depth,color}_frame
                                       -> camera_{depth,color}_optical_frame

The depth camera_info is written before the colour one, so that a reader which takes the first
calibration channel for the colour camera gets the wrong one.

  /tmp/bagvenv/bin/python tools/make_ros2_unaligned_bag.py EXPORT_DIR OUT_DIR
  (OUT_DIR/OUT_DIR's-name.mcap is the MCAP file)
"""

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
from PIL import Image
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_realsense_bag import rotation_to_quaternion  # noqa: E402

FRAME_NS = 33_333_333
COLOR_LAG_NS = 3_000_000
# Optical axes (x right, y down, z forward) in a ROS body frame (x forward, y left, z up).
OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("export", type=Path)
    ap.add_argument("out", type=Path)
    args = ap.parse_args()
    rig = json.loads((args.export / "depth_camera.json").read_text())
    if abs(rig["depth_unit_m"] - 0.001) > 1e-12:
        raise SystemExit("ROS depth images are in mm: export with depth_unit_m 0.001")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types

    def header(ns, frame_id):
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
            frame_id=frame_id)

    def camera_info(cam, frame_id):
        k = np.array([cam["fx"], 0, cam["cx"], 0, cam["fy"], cam["cy"], 0, 0, 1], dtype=np.float64)
        p = np.array([cam["fx"], 0, cam["cx"], 0, 0, cam["fy"], cam["cy"], 0, 0, 0, 1, 0], dtype=np.float64)
        roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        return T["sensor_msgs/msg/CameraInfo"](
            header=header(0, frame_id), height=cam["height"], width=cam["width"], distortion_model="plumb_bob",
            d=np.zeros(5), k=k, r=np.eye(3).reshape(9), p=p, binning_x=0, binning_y=0, roi=roi)

    def image(ns, frame_id, arr, encoding):
        h = arr.shape[0]
        data = np.ascontiguousarray(arr).view(np.uint8).reshape(-1)
        return T["sensor_msgs/msg/Image"](header=header(ns, frame_id), height=h, width=arr.shape[1],
                                          encoding=encoding, is_bigendian=0, step=data.size // h, data=data)

    def stamped(parent, child, r, t):
        V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
        q = rotation_to_quaternion(r)
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(0, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=V(x=t[0], y=t[1], z=t[2]), rotation=Q(x=q[0], y=q[1], z=q[2], w=q[3])))

    # depth_to_color D maps depth-optical into colour-optical coordinates. With the depth frame at
    # the link, the colour frame's pose in the link is O·D⁻¹·O⁻¹ (O: optical → body axes).
    d_rot = np.array(rig["depth_to_color"]["rotation"])
    d_t = np.array(rig["depth_to_color"]["translation"])
    inv_rot, inv_t = d_rot.T, -d_rot.T @ d_t
    color_rot = OPTICAL @ inv_rot @ OPTICAL.T
    color_t = OPTICAL @ inv_t
    tf = T["tf2_msgs/msg/TFMessage"](transforms=[
        stamped("camera_link", "camera_depth_frame", np.eye(3), [0, 0, 0]),
        stamped("camera_depth_frame", "camera_depth_optical_frame", OPTICAL, [0, 0, 0]),
        stamped("camera_link", "camera_color_frame", color_rot, color_t),
        stamped("camera_color_frame", "camera_color_optical_frame", OPTICAL, [0, 0, 0]),
    ])

    frames = sorted((args.export / "depth_camera").glob("*.png"))
    if not frames:
        raise SystemExit(f"{args.export}/depth_camera/ has no frames: export with --depth-camera")
    writer = Writer(args.out, version=9, storage_plugin=StoragePlugin.MCAP)
    conns = {}

    def write(topic, msgtype, ns, msg):
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
        writer.write(conns[topic], ns, ts.serialize_cdr(msg, msgtype))

    writer.open()
    try:
        start = 1_700_000_000 * 1_000_000_000
        write("/tf_static", "tf2_msgs/msg/TFMessage", start, tf)
        for depth_png in frames:
            n = int(depth_png.stem)
            depth = np.array(Image.open(depth_png)).astype("<u2")
            color = np.array(Image.open(args.export / "color" / depth_png.name).convert("RGB"))
            td = start + n * FRAME_NS
            tc = td + COLOR_LAG_NS
            write("/camera/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo", td,
                  camera_info(rig["depth"], "camera_depth_optical_frame"))
            write("/camera/camera/depth/image_rect_raw", "sensor_msgs/msg/Image", td,
                  image(td, "camera_depth_optical_frame", depth, "16UC1"))
            write("/camera/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", tc,
                  camera_info(rig["color"], "camera_color_optical_frame"))
            write("/camera/camera/color/image_raw", "sensor_msgs/msg/Image", tc,
                  image(tc, "camera_color_optical_frame", color, "rgb8"))
    finally:
        writer.close()
    files = list(args.out.glob("*.mcap"))
    print(f"wrote {args.out}: {len(frames)} frames, {', '.join(f'{f.name} {f.stat().st_size} bytes' for f in files)}")


if __name__ == "__main__":
    main()
