"""Decode a ROS 2 CDR payload with rosbags (an independent decoder) and print it as JSON.

Usage: cdr_decode.py TYPE FILE   e.g. geometry_msgs/msg/PoseArray poses.cdr
"""
import json
import sys

from rosbags.typesys import Stores, get_typestore


def to_plain(value):
    if hasattr(value, "__dataclass_fields__"):
        return {k: to_plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


type_name, path = sys.argv[1], sys.argv[2]
store = get_typestore(Stores.ROS2_HUMBLE)
with open(path, "rb") as f:
    data = f.read()
print(json.dumps(to_plain(store.deserialize_cdr(data, type_name))))
