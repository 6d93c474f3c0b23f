"""
Write a bag until killed, for tests/test_bag_crash.py (no ROS: the bag tools only).

`python bag_writer_worker.py BAG STORAGE [PAYLOAD_BYTES]`: writes geometry_msgs/WrenchStamped
messages whose force.x is the sequence number, about one per millisecond, with a flush period
of 0.2 s, and prints `written N` every 100 messages. A BagError (disk full) is printed as
`error: ...` and ends the process with exit code 3 after closing the bag.
"""

import sys
import time

from neck_bringup.bag_tools import BagError, BagWriter
from rosbags.typesys import get_typestore, Stores


def main():
    """Write until killed or until the storage refuses."""
    path, storage = sys.argv[1], sys.argv[2]
    payload = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    store = get_typestore(Stores.ROS2_JAZZY)
    wrench_type = store.types['geometry_msgs/msg/WrenchStamped']
    header_type = store.types['std_msgs/msg/Header']
    time_type = store.types['builtin_interfaces/msg/Time']
    vector = store.types['geometry_msgs/msg/Vector3']
    inner = store.types['geometry_msgs/msg/Wrench']
    writer = BagWriter(path, storage=storage, flush_period=0.2)
    writer.add_topic('/neck/head_wrench', 'geometry_msgs/msg/WrenchStamped')
    sequence = 0
    try:
        while True:
            message = wrench_type(header_type(time_type(sequence, 0), 'x' * payload),
                                  inner(vector(float(sequence), 0.0, 0.0),
                                        vector(0.0, 0.0, 0.0)))
            writer.write('/neck/head_wrench', message, time.time_ns())
            sequence += 1
            if sequence % 100 == 0:
                print(f'written {sequence}', flush=True)
            time.sleep(0.001)
    except BagError as error:
        print(f'error: {error}', flush=True)
        writer.close()
        sys.exit(3)


if __name__ == '__main__':
    main()
