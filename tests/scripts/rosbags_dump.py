"""Dump every message of an MCAP run log as JSON lines, decoded by the Python `rosbags`
reader from the schemas embedded in the file (no type store of ours). Used by the
rosbags-compatibility test of src/runlog."""
import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def to_py(obj):
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, (bytes, bytearray)):
        return list(obj)
    if isinstance(obj, (list, tuple)):
        return [to_py(x) for x in obj]
    if hasattr(obj, "__dataclass_fields__"):
        return {k: to_py(getattr(obj, k)) for k in obj.__dataclass_fields__ if k != "__msgtype__"}
    return obj


def main():
    with AnyReader([Path(sys.argv[1])]) as reader:
        for conn, timestamp, raw in reader.messages(connections=reader.connections):
            msg = reader.deserialize(raw, conn.msgtype)
            print(json.dumps({"topic": conn.topic, "type": conn.msgtype, "t": timestamp, "msg": to_py(msg)}))


if __name__ == "__main__":
    main()
