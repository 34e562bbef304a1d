"""What a log the workbench writes holds: the workbench layout and the ROS 2 rig layout.

Workbench layout (``servopneu.log`` version 1), what ``servopneu.datasets.logformat.write_log``
writes and :mod:`.reader` reads without a rig file:

- JSON message encoding with ``jsonschema`` schemas, zstd-compressed chunks, ``log_time`` in ns;
- one topic per sensor group (:data:`LAYOUT_TOPICS`), each message carrying its time as
  ``"timestamp": {"sec", "nsec"}`` next to the values in SI:

  ======================  ==========================  ======================================
  topic                   schema                      fields
  ======================  ==========================  ======================================
  ``/servopneu/position``   ``servopneu.Position``      ``y`` [m]
  ``/servopneu/pressures``  ``servopneu.Pressures``     ``p1``, ``p2``, ``ps`` [Pa absolute]
  ``/servopneu/valve``      ``servopneu.Valve``         ``u`` [V, relative to the null]
  ``/servopneu/reference``  ``servopneu.Reference``     ``y_ref`` [m]
  ``/servopneu/temperature`` ``servopneu.Temperature``  ``T`` [K]
  ======================  ==========================  ======================================

- MCAP metadata records (values are str -> str, so every value is JSON-encoded):
  :data:`METADATA_LAYOUT` (``format``, ``version``, ``signals``: signal -> [topic, field]),
  :data:`METADATA_RIG` (the :class:`~servopneu.plant.rig.RigGeometry` fields) and
  :data:`METADATA_EXPERIMENT` (what was run: ``kind`` such as ``"valve-step"``, ``"motion"``,
  ``"presliding"``, ``"tracking"``, plus the settings a reader needs). Never the truth.

ROS 2 rig layout: where a ROS 2 rig log (``servopneu.datasets.logformat.write_ros2_log``, the
plan's command files) puts each signal (:data:`ROS2_SIGNALS`: topic, message type, field) and the
message definitions rosbag2 stores as MCAP schemas (:data:`MSGDEFS`).

Defined here, below both the log reader and the writers of ``servopneu.datasets``, so that reading
a log never needs the synthetic-data package.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from servopneu.plant.errors import InputError

LAYOUT_FORMAT = "servopneu.log"
LAYOUT_VERSION = 1
METADATA_LAYOUT = "servopneu.layout"
METADATA_RIG = "servopneu.rig"
METADATA_EXPERIMENT = "servopneu.experiment"

#: a fixed epoch for written logs [ns since the Unix epoch], so that the same frame gives
#: byte-identical files (stable checksums in bundle provenance)
DEFAULT_START_NS = 1_700_000_000_000_000_000


@dataclass(frozen=True)
class LayoutTopic:
    """One topic of the workbench layout: its schema name and the signals it carries."""

    topic: str
    schema_name: str
    signals: tuple[str, ...]


LAYOUT_TOPICS: tuple[LayoutTopic, ...] = (
    LayoutTopic("/servopneu/position", "servopneu.Position", ("y",)),
    LayoutTopic("/servopneu/pressures", "servopneu.Pressures", ("p1", "p2", "ps")),
    LayoutTopic("/servopneu/valve", "servopneu.Valve", ("u",)),
    LayoutTopic("/servopneu/reference", "servopneu.Reference", ("y_ref",)),
    LayoutTopic("/servopneu/temperature", "servopneu.Temperature", ("T",)),
)


def decode_metadata(values: Mapping[str, str], where: str) -> dict[str, Any]:
    """Decode an MCAP metadata record whose every value is JSON text.

    Parameters
    ----------
    values : the record's name -> str map
    where : names the record in error messages

    Returns
    -------
    dict
        name -> decoded value.

    Raises
    ------
    InputError
        A value that is not JSON.
    """
    out: dict[str, Any] = {}
    for key, text in values.items():
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}.{key}: expected a JSON value, found {text[:60]!r} ({exc.msg})") from None
    return out


# --- ROS 2 rig logs -------------------------------------------------------------------------

_TIME_MSGDEF = """================================================================================
MSG: builtin_interfaces/Time
# Time indicates a specific point in time, relative to a clock's 0 point.
int32 sec
uint32 nanosec
"""

_HEADER_MSGDEF = """================================================================================
MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id
""" + _TIME_MSGDEF

#: ROS 2 message definitions (the concatenated ``ros2msg`` text rosbag2 stores as MCAP schema)
MSGDEFS: Mapping[str, str] = MappingProxyType(
    {
        "sensor_msgs/msg/JointState": (
            "# This is a message that holds data to describe the state of a set of joints.\n"
            "std_msgs/Header header\n\n"
            "string[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\n"
        ) + _HEADER_MSGDEF,
        "sensor_msgs/msg/FluidPressure": (
            "# Single pressure reading for fluids (air, water, etc); absolute pressure in Pa.\n"
            "std_msgs/Header header\n\nfloat64 fluid_pressure\nfloat64 variance\n\n"
        ) + _HEADER_MSGDEF,
        "sensor_msgs/msg/Temperature": (
            "# Single temperature reading, in degrees Celsius.\n"
            "std_msgs/Header header\n\nfloat64 temperature\nfloat64 variance\n\n"
        ) + _HEADER_MSGDEF,
        "std_msgs/msg/Float64": "float64 data\n",
    }
)


@dataclass(frozen=True)
class Ros2Signal:
    """Where a ROS 2 rig log puts a signal: default topic, message type, field path, frame id."""

    topic: str
    datatype: str
    field: str
    frame_id: str = ""


ROS2_SIGNALS: Mapping[str, Ros2Signal] = MappingProxyType(
    {
        "y": Ros2Signal("/rig/cylinder/joint_states", "sensor_msgs/msg/JointState", "position[0]", "cylinder"),
        "p1": Ros2Signal("/rig/chamber1/pressure", "sensor_msgs/msg/FluidPressure", "fluid_pressure", "chamber1"),
        "p2": Ros2Signal("/rig/chamber2/pressure", "sensor_msgs/msg/FluidPressure", "fluid_pressure", "chamber2"),
        "ps": Ros2Signal("/rig/supply/pressure", "sensor_msgs/msg/FluidPressure", "fluid_pressure", "supply"),
        "u": Ros2Signal("/rig/valve/command", "std_msgs/msg/Float64", "data"),
        "y_ref": Ros2Signal("/rig/reference/position", "std_msgs/msg/Float64", "data"),
        "T": Ros2Signal("/rig/supply/temperature", "sensor_msgs/msg/Temperature", "temperature", "supply"),
    }
)

#: raw units a ROS 2 log uses by default, as (scale, offset) with SI = raw * scale + offset:
#: sensor_msgs/Temperature is in degrees Celsius
ROS2_DEFAULT_UNITS: Mapping[str, tuple[float, float]] = MappingProxyType({"T": (1.0, 273.15)})
