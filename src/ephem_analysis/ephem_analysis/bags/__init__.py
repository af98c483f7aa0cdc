"""ephem bags: rosbag2 bags of one trial each, written with ``rosbags`` and read back as dataclasses.

- :mod:`.types`: the typestore and dataclass <-> ROS message conversion;
- :mod:`.provenance`: the software version and the trial's ``custom_data``;
- :mod:`.writer`: :class:`BagWriter`, signal-safe, flushed every N steps;
- :mod:`.recovery`: :func:`recover_bag` for bags of killed writers (the ``mcap`` package);
- :mod:`.reader`: :func:`read_bag` (metrics rows), :func:`iter_messages`, :func:`read_info`.
"""

from ephem_core.errors import BagError

from ephem_analysis.bags.provenance import custom_data_for, decode_custom_data, software_version
from ephem_analysis.bags.reader import STATE_TOPIC, TrialResult, iter_messages, read_bag, read_info
from ephem_analysis.bags.recovery import KILLED_SUFFIX, RecoveryResult, is_unfinished, recover_bag, storage_file
from ephem_analysis.bags.types import CLOCK_TYPE, DEFAULT_DT, dt_ns_of, from_ros, msgtype_of, to_ros, typestore
from ephem_analysis.bags.writer import PARTIAL_FILE, BagWriter

__all__ = [
    "CLOCK_TYPE",
    "DEFAULT_DT",
    "KILLED_SUFFIX",
    "PARTIAL_FILE",
    "STATE_TOPIC",
    "BagError",
    "BagWriter",
    "RecoveryResult",
    "TrialResult",
    "custom_data_for",
    "decode_custom_data",
    "dt_ns_of",
    "from_ros",
    "is_unfinished",
    "iter_messages",
    "msgtype_of",
    "read_bag",
    "read_info",
    "recover_bag",
    "software_version",
    "storage_file",
    "to_ros",
    "typestore",
]
