"""Cyclone-to-Cyclone baseline for the start-up measurement of tests/ros_interop.rs: a Cyclone
DDS participant that subscribes to rt/odom (the peer's Odometry, same QoS) and prints, as one
JSON line, the seconds from just before its participant was created to the first sample.

Usage: python cyclone_first_odom.py DOMAIN_ID TIMEOUT_S (run next to cyclone_peer.py)
"""

import json
import sys
import time

started = time.monotonic()

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader, InvalidSample  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from cyclone_peer import Odometry  # noqa: E402


def main():
    domain = int(sys.argv[1])
    timeout_s = float(sys.argv[2])
    qos = Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
    )
    imported = time.monotonic()
    dp = DomainParticipant(domain)
    reader = DataReader(dp, Topic(dp, "rt/odom", Odometry, qos=qos), qos=qos)
    while time.monotonic() - imported < timeout_s:
        for s in reader.take(N=10):
            if not isinstance(s, InvalidSample):
                now = time.monotonic()
                print(json.dumps({"first_odom_s": now - imported, "with_imports_s": now - started}), flush=True)
                return 0
        time.sleep(0.005)
    print(json.dumps({"timeout": True}), flush=True)
    return 3


if __name__ == "__main__":
    sys.exit(main())
