"""Open a brule run log as a rosbag2 bag directory with the Python `rosbags` reader (its
rosbag2 Reader: metadata.yaml + the MCAP it lists) and print, as JSON lines, one line per topic
with its type, the message count metadata.yaml gives, the messages actually read, and the
offered QoS profiles rosbags parsed. Used by the bag test of src/runlog."""
import json
import sys
from collections import Counter
from pathlib import Path

from rosbags.rosbag2 import Reader


def main():
    with Reader(Path(sys.argv[1])) as reader:
        read = Counter()
        for conn, _timestamp, raw in reader.messages():
            read[conn.topic] += 1
        for conn in reader.connections:
            print(json.dumps({
                "topic": conn.topic,
                "type": conn.msgtype,
                "count": conn.msgcount,
                "read": read[conn.topic],
                "qos": [
                    {
                        "history": q.history.value,
                        "depth": q.depth,
                        "reliability": q.reliability.value,
                        "durability": q.durability.value,
                    }
                    for q in conn.ext.offered_qos_profiles
                ],
            }))


if __name__ == "__main__":
    main()
