"""rosbag2-compatible MCAP bags: reading, writing, recording, playing and recovering.

A library of its own: it imports nothing else of the project but the base layer's stop
signals (``leveling_common.node_main``, for the command lines), so any ROS 2 Python code can
use it. rclpy is imported only where a function needs it (recording, playing, decoding).
Recovery is the `recover` module (`bag-recover`).

    from leveling_bag import BagReader, BagWriter, Recorder, Player, BagError

Every chunk read is CRC-checked; damage is a `BagError` or, with
``BagReader(path, on_damage=...)``, a `Damage` report per skipped chunk.
"""

from .errors import BagError
from .play import Player
from .reader import BagMessage, BagReader, Damage
from .record import Recorder
from .topic import Topic
from .writer import BagWriter, McapFile

__all__ = [
    "BagError",
    "BagMessage",
    "BagReader",
    "BagWriter",
    "Damage",
    "McapFile",
    "Player",
    "Recorder",
    "Topic",
]
