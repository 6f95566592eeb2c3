"""Writes the hand-made seed inputs of the fuzz corpora (the others are the repository's own
maps, launch configs and calibrations, copied by fuzz/smoke.sh --seed). CDR payloads and a
small uncompressed MCAP are built here byte by byte, so that the seeds do not depend on a
build of brule. Usage: python3 fuzz/scripts/make_seeds.py fuzz/corpus"""
import struct
import sys
import zlib
from pathlib import Path


class Cdr:
    """Little-endian CDR (XCDR1) with the 4-byte encapsulation header; alignment is relative
    to the byte after the header, as ROS 2 expects."""

    def __init__(self):
        self.body = bytearray()

    def align(self, n):
        while len(self.body) % n:
            self.body.append(0)

    def u8(self, v):
        self.body += struct.pack("<B", v)

    def u32(self, v):
        self.align(4)
        self.body += struct.pack("<I", v)

    def i32(self, v):
        self.align(4)
        self.body += struct.pack("<i", v)

    def f64(self, v):
        self.align(8)
        self.body += struct.pack("<d", v)

    def string(self, s):
        b = s.encode() + b"\0"
        self.u32(len(b))
        self.body += b

    def header(self, sec, nsec, frame):
        self.i32(sec)
        self.u32(nsec)
        self.string(frame)

    def bytes(self):
        return b"\x00\x01\x00\x00" + bytes(self.body)


def twist(c, v, w):
    for x in (v, 0.0, 0.0, 0.0, 0.0, w):
        c.f64(x)


def odometry():
    c = Cdr()
    c.header(1, 500, "odom")
    c.string("base_link")
    for x in (1.0, 2.0, 0.0, 0.0, 0.0, 0.0998, 0.995):
        c.f64(x)
    for i in range(36):
        c.f64(0.01 if i % 7 == 0 else 0.0)
    twist(c, 0.3, -0.1)
    for i in range(36):
        c.f64(0.001 if i % 7 == 0 else 0.0)
    return c.bytes()


def image(w=8, h=6, step=8, enc="mono8"):
    c = Cdr()
    c.header(2, 0, "front_optical")
    c.u32(h)
    c.u32(w)
    c.string(enc)
    c.u8(0)
    c.u32(step)
    data = bytes((x * 31) % 256 for x in range(step * h))
    c.u32(len(data))
    c.body += data
    return c.bytes()


def camera_info():
    c = Cdr()
    c.header(2, 0, "front_optical")
    c.u32(480)
    c.u32(640)
    c.string("plumb_bob")
    c.u32(5)
    for x in (-0.1, 0.01, 0.0, 0.0, 0.0):
        c.f64(x)
    for x in (500, 0, 319.5, 0, 500, 239.5, 0, 0, 1):
        c.f64(x)
    for x in (1, 0, 0, 0, 1, 0, 0, 0, 1):
        c.f64(x)
    for x in (500, 0, 319.5, 0, 0, 500, 239.5, 0, 0, 0, 1, 0):
        c.f64(x)
    c.u32(0)
    c.u32(0)
    for _ in range(4):
        c.u32(0)
    c.u8(0)
    return c.bytes()


def twist_msg():
    c = Cdr()
    twist(c, 0.5, 0.2)
    return c.bytes()


def twist_stamped():
    c = Cdr()
    c.header(3, 7, "base_link")
    twist(c, 0.5, 0.2)
    return c.bytes()


def record(op, body):
    return struct.pack("<BQ", op, len(body)) + body


def mcap_string(s):
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def small_mcap():
    """Header, a schema and channel, two odometry messages in an uncompressed chunk, a
    metadata record, data end and footer (no summary)."""
    magic = b"\x89MCAP0\r\n"
    out = bytearray(magic)
    out += record(0x01, mcap_string("ros2") + mcap_string("fuzz-seed"))
    schema = struct.pack("<H", 1) + mcap_string("nav_msgs/msg/Odometry") + mcap_string("ros2msg")
    text = b"std_msgs/Header header\nstring child_frame_id\n"
    schema += struct.pack("<I", len(text)) + text
    channel = struct.pack("<HH", 1, 1) + mcap_string("/odom") + mcap_string("cdr") + struct.pack("<I", 0)
    records = record(0x03, schema) + record(0x04, channel)
    payload = odometry()
    for seq in (1, 2):
        msg = struct.pack("<HIQQ", 1, seq, seq * 1000, seq * 1000) + payload
        records += record(0x05, msg)
    chunk = struct.pack("<QQQI", 1000, 2000, len(records), zlib.crc32(records))
    chunk += mcap_string("") + struct.pack("<Q", len(records)) + records
    out += record(0x06, chunk)
    meta = mcap_string("brule_run") + struct.pack("<I", 0)
    out += record(0x0C, meta)
    out += record(0x0F, struct.pack("<I", 0))
    out += record(0x02, struct.pack("<QQI", 0, 0, 0))
    out += magic
    return bytes(out)


def main():
    root = Path(sys.argv[1])
    seeds = {
        "ros_msgs": {
            "odometry": b"\x00" + odometry(),
            "image": b"\x01" + image(),
            "image_rgb": b"\x01" + image(4, 4, 12, "rgb8"),
            "camera_info": b"\x02" + camera_info(),
            "twist": b"\x03" + twist_msg(),
            "twist_stamped": b"\x04" + twist_stamped(),
        },
        "run_log": {"small": small_mcap()},
        "detector": {
            # width 16, height 12, stride +0, family 0 (tag16h5), then pixels
            "blocks": struct.pack("<HHBB", 16, 12, 0, 0) + bytes((x // 4 % 2) * 255 for x in range(16 * 12)),
            "strided": struct.pack("<HHBB", 20, 10, 4, 2) + bytes(range(24 * 10)),
        },
    }
    for target, files in seeds.items():
        d = root / target
        d.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (d / f"seed-{name}").write_bytes(data)


if __name__ == "__main__":
    main()
