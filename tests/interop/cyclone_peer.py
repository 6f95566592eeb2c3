"""A ROS 2-shaped peer on Eclipse Cyclone DDS (PyPI `cyclonedds`), for tests/ros_interop.rs.

It publishes nav_msgs/Odometry on rt/odom and sensor_msgs/Image + CameraInfo on
rt/cam0/image_raw and rt/cam0/camera_info (a 320x240 rgb8 image: 230 KB, so DDS fragments it),
and listens to geometry_msgs/Twist on rt/cmd_vel and nav_msgs/Path on rt/brule/plan. It prints
one JSON line per received message and exits 0 once it has seen a Twist and a Path, or 3 after
the timeout. The IDL mirrors the ROS 2 definitions field by field; this file is written for this
project (no ROS installation needed).

Usage: python cyclone_peer.py DOMAIN_ID TIMEOUT_S
"""

import faulthandler
import json
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader, InvalidSample
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64
    y: t.float64
    z: t.float64
    w: t.float64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: t.array[t.float64, 36]


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: t.array[t.float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class Path(IdlStruct, typename="nav_msgs::msg::dds_::Path_"):
    header: Header
    poses: t.sequence[PoseStamped]


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: t.uint32
    width: t.uint32
    encoding: str
    is_bigendian: t.uint8
    step: t.uint32
    data: t.sequence[t.uint8]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: t.uint32
    y_offset: t.uint32
    height: t.uint32
    width: t.uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header
    height: t.uint32
    width: t.uint32
    distortion_model: str
    d: t.sequence[t.float64]
    k: t.array[t.float64, 9]
    r: t.array[t.float64, 9]
    p: t.array[t.float64, 12]
    binning_x: t.uint32
    binning_y: t.uint32
    roi: RegionOfInterest


W, H = 320, 240


def odometry(k):
    """Message k: the same formula the Rust test checks against."""
    yaw = 0.02 * k
    import math

    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = 0.09, 0.04, 0.01
    return Odometry(
        header=Header(stamp=Time(sec=100 + k, nanosec=250_000_000), frame_id="odom"),
        child_frame_id="base_link",
        pose=PoseWithCovariance(
            pose=Pose(
                position=Point(x=0.5 * k, y=1.0 - 0.25 * k, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
            ),
            covariance=cov,
        ),
        twist=TwistWithCovariance(
            twist=Twist(linear=Vector3(x=0.75, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=-0.5)),
            covariance=[0.0] * 36,
        ),
    )


def image(k):
    """rgb8, pixel (u, v) = (u % 256, v % 256, k % 256); the main loop sends image k % 4."""
    row = bytearray()
    for u in range(W):
        row += bytes((u % 256, 0, k % 256))
    data = bytearray()
    for v in range(H):
        r = bytearray(row)
        r[1::3] = bytes([v % 256]) * W
        data += r
    return Image(
        header=Header(stamp=Time(sec=200 + k, nanosec=0), frame_id="cam0_optical"),
        height=H,
        width=W,
        encoding="rgb8",
        is_bigendian=0,
        step=W * 3,
        data=list(data),
    )


def info(k):
    return CameraInfo(
        header=Header(stamp=Time(sec=200 + k, nanosec=0), frame_id="cam0_optical"),
        height=H,
        width=W,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=[300.0, 0.0, 160.0, 0.0, 300.0, 120.0, 0.0, 0.0, 1.0],
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=[300.0, 0.0, 160.0, 0.0, 0.0, 300.0, 120.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x=0,
        binning_y=0,
        roi=RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def main():
    faulthandler.enable()  # a crash in the C library prints a trace instead of vanishing
    domain = int(sys.argv[1])
    timeout_s = float(sys.argv[2])
    qos = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
    )
    dp = DomainParticipant(domain)
    odom_w = DataWriter(dp, Topic(dp, "rt/odom", Odometry, qos=qos), qos=qos)
    img_w = DataWriter(dp, Topic(dp, "rt/cam0/image_raw", Image, qos=qos), qos=qos)
    info_w = DataWriter(dp, Topic(dp, "rt/cam0/camera_info", CameraInfo, qos=qos), qos=qos)
    twist_r = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist, qos=qos), qos=qos)
    path_r = DataReader(dp, Topic(dp, "rt/brule/plan", Path, qos=qos), qos=qos)
    images = [image(k) for k in range(4)]
    got_twist = got_path = False
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < timeout_s:
        odom_w.write(odometry(k))
        info_w.write(info(k))
        im = images[k % 4]
        im.header.stamp = Time(sec=200 + k, nanosec=0)
        img_w.write(im)
        for s in twist_r.take(N=10):
            if isinstance(s, InvalidSample):
                continue
            got_twist = True
            print(json.dumps({"twist": [s.linear.x, s.linear.y, s.linear.z, s.angular.x, s.angular.y, s.angular.z]}), flush=True)
        for s in path_r.take(N=10):
            if isinstance(s, InvalidSample):
                continue
            got_path = True
            poses = [[p.pose.position.x, p.pose.position.y, p.pose.orientation.z, p.pose.orientation.w] for p in s.poses]
            print(json.dumps({"path": poses, "frame_id": s.header.frame_id}), flush=True)
        if got_twist and got_path:
            return 0
        k += 1
        time.sleep(0.05)
    print(json.dumps({"timeout": True, "twist": got_twist, "path": got_path}), flush=True)
    return 3


if __name__ == "__main__":
    sys.exit(main())
