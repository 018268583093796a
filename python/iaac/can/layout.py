"""The frame layout of the CAN six-axis F/T sensor (docs/can.md has the table; the package file
``iaac_ft.dbc`` is the same layout for cantools and any DBC tool).

Classic CAN 2.0A (11-bit identifiers), two data frames of 8 bytes per sample, sent in this order:

- ``base_id``     (0x1A0 by default): Fx, Fy, Fz;
- ``base_id + 1`` (0x1A1):            Tx, Ty, Tz.

Each frame, little-endian (Intel byte order):

====== ========================================================================================
bytes  content
====== ========================================================================================
0–1    channel 1, int16, two's complement (Fx or Tx)
2–3    channel 2, int16 (Fy or Ty)
4–5    channel 3, int16 (Fz or Tz)
6      bits 0–3: sequence counter (0…15, +1 per sample, wraps; both frames of a sample carry the
       same value); bits 4–7: status (0 = valid; :data:`STATUS_OVERRANGE`,
       :data:`STATUS_SENSOR_FAULT`; bits 6–7 reserved, sent 0)
7      CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over the identifier as two bytes,
       little-endian, then bytes 0–6
====== ========================================================================================

Resolution: :data:`FORCE_RESOLUTION` N and :data:`TORQUE_RESOLUTION` N·m per count, so the range
is ±655.34 N and ±32.767 N·m (count ±32767; a reading beyond it is sent clipped with
:data:`STATUS_OVERRANGE` set).

Why a CRC and a 4-bit counter rather than a whole counter byte and a status byte: CAN's own CRC
only protects the wire; a payload corrupted in a gateway, a buffer or the sensor's firmware
arrives with a valid CAN CRC. The end-to-end check is the AUTOSAR E2E profile 1 pattern (a CRC-8
over a data identifier and the payload, a 4-bit alive counter): the identifier in the CRC also
catches a frame that arrives on the wrong identifier. Sixteen counter values tell a gap of up to
15 samples; a longer silence is caught by the sample's age in the cycle.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

__all__ = [
    "COUNTER_MODULO",
    "DBC_FILE",
    "DEFAULT_BASE_ID",
    "DLC",
    "FORCE",
    "FORCE_RESOLUTION",
    "MAX_COUNT",
    "STATUS_LINK_FAULT",
    "STATUS_OVERRANGE",
    "STATUS_SENSOR_FAULT",
    "TORQUE",
    "TORQUE_RESOLUTION",
    "FrameLayout",
    "dbc_path",
]

#: Identifier of the force frame unless configured (``force_sensor.base_id``).
DEFAULT_BASE_ID = 0x1A0
#: Data length of both frames, bytes.
DLC = 8
#: N per count of Fx, Fy, Fz.
FORCE_RESOLUTION = 0.02
#: N·m per count of Tx, Ty, Tz.
TORQUE_RESOLUTION = 0.001
#: Largest count magnitude sent (int16 without −32768, so the range is symmetric).
MAX_COUNT = 32767
#: Values of the sequence counter (4 bits).
COUNTER_MODULO = 16
#: Status bit: a channel was beyond the range and is sent clipped.
STATUS_OVERRANGE = 0x1
#: Status bit: the sensor's own self-check failed (strain-gauge bridge, supply).
STATUS_SENSOR_FAULT = 0x2
#: Status the reader publishes (never on the wire: above the 4 status bits) when bad frames
#: persist beyond ``force_sensor.max_bad_frames``; the cycle's sensor-status fault.
STATUS_LINK_FAULT = 0x100
#: Index of the force frame and of the torque frame (the order they are sent in).
FORCE, TORQUE = 0, 1
#: Name of the DBC file shipped in this package.
DBC_FILE = "iaac_ft.dbc"


@dataclass(frozen=True)
class FrameLayout:
    """Where the sensor's frames are: the force frame on ``base_id``, the torque frame on
    ``base_id + 1`` (both 11-bit).

    Raises:
        ValueError: ``base_id`` is not in [0, 0x7FE].
    """

    base_id: int = DEFAULT_BASE_ID

    def __post_init__(self) -> None:
        if (
            isinstance(self.base_id, bool)
            or not isinstance(self.base_id, int)
            or not 0 <= self.base_id <= 0x7FE
        ):
            raise ValueError(
                f"base_id = {self.base_id!r} is out of range; allowed: an 11-bit "
                "identifier in [0, 0x7FE] (the torque frame is base_id + 1)"
            )

    @property
    def ids(self) -> tuple[int, int]:
        """The force frame's and the torque frame's identifiers."""
        return (self.base_id, self.base_id + 1)

    def frame_of(self, arbitration_id: int) -> int | None:
        """:data:`FORCE` or :data:`TORQUE` for one of the two identifiers, else None."""
        i = arbitration_id - self.base_id
        return i if i in (FORCE, TORQUE) else None

    @staticmethod
    def resolution(frame: int) -> float:
        """Units per count of the frame's channels (N or N·m)."""
        return FORCE_RESOLUTION if frame == FORCE else TORQUE_RESOLUTION


def dbc_path() -> str:
    """Path of the shipped DBC file (the default base identifier, 0x1A0)."""
    return str(resources.files("iaac.can").joinpath(DBC_FILE))


def dbc_text(base_id: int = DEFAULT_BASE_ID) -> str:
    """The shipped DBC file with the frames on ``base_id`` and ``base_id + 1`` (a sensor
    configured off the default identifiers), written by cantools; comments kept.

    Raises:
        ValueError: ``base_id`` out of range (as :class:`FrameLayout`).
    """
    import cantools  # imported on use: the reader and codec never need it

    layout = FrameLayout(base_id)
    db = cantools.database.load_file(dbc_path())
    assert isinstance(db, cantools.database.can.Database)  # a .dbc file is a CAN database
    for message in db.messages:
        message.frame_id = layout.ids[FORCE if message.name == "FT_FORCE" else TORQUE]
    return db.as_dbc_string(sort_signals=None)  # the signals in the file's order
