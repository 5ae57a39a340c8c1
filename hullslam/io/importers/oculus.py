"""Oculus raw ping files: the Blueprint Subsea Oculus network messages, concatenated as they
came off the wire (the format liboculus reads and writes, e.g. ``three_pings_8bit.raw``).

Each message is a 16-byte header (u16 0x4F53 "SO", u16 source and destination ids, u16 message
id, u16 version, u32 payload size, u16 spare) and its payload, little-endian and packed. Ping
results have message id 0x23 (SimplePingResult): version 0/1 (OculusSimplePingResult) or 2
(OculusSimplePingResult2, with heading/pitch/roll and a floating-point start time in seconds
since power-up). The bearing table (i16, 0.01 deg) follows the fixed fields; the image of
nRanges rows x nBeams columns, 8 or 16 bit, starts at imageOffset, each row prefixed by a
4-byte gain when flag bit 2 is set. Range bin i lies at i x rangeResolution. Other messages
(status, user config) are skipped.

Oculus bearings are positive to starboard and the table runs from port to starboard, so the
columns keep their order and the bearings change sign (the contract's are positive to the
left). Version 0/1 pings carry no clock with a documented unit: their times come from the
ping id and the ``rate_hz`` of the import YAML (dropped pings keep their time slot).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from hullslam import HullSlamError
from hullslam.config.base import StrictModel
from hullslam.io.importers.base import (
    ImportSummary,
    Ping,
    Progress,
    RecordingBuilder,
    SonarSettings,
    left_to_right,
)

MAGIC = 0x4F53
SIMPLE_PING_RESULT = 0x23

HEADER = np.dtype([("oculus_id", "<u2"), ("src", "<u2"), ("dst", "<u2"), ("msg_id", "<u2"),
                   ("version", "<u2"), ("payload_size", "<u4"), ("spare", "<u2")])
_FIRE = [("head", HEADER), ("master_mode", "u1"), ("ping_rate", "u1"), ("network_speed", "u1"),
         ("gamma", "u1"), ("flags", "u1"), ("range", "<f8"), ("gain_percent", "<f8"),
         ("speed_of_sound", "<f8"), ("salinity", "<f8")]
PING_V1 = np.dtype([("fire", np.dtype(_FIRE)), ("ping_id", "<u4"), ("status", "<u4"),
                    ("frequency", "<f8"), ("temperature", "<f8"), ("pressure", "<f8"),
                    ("speed_of_sound_used", "<f8"), ("ping_start_time", "<u4"),
                    ("data_size", "u1"), ("range_resolution", "<f8"), ("n_ranges", "<u2"),
                    ("n_beams", "<u2"), ("image_offset", "<u4"), ("image_size", "<u4"),
                    ("message_size", "<u4")])
_FIRE2 = [*_FIRE, ("ext_flags", "<u4"), ("reserved0", "<u4", (2,)), ("beacon_hz", "<u4"),
          ("reserved1", "<u4", (5,))]
PING_V2 = np.dtype([("fire", np.dtype(_FIRE2)), ("ping_id", "<u4"), ("status", "<u4"),
                    ("frequency", "<f8"), ("temperature", "<f8"), ("pressure", "<f8"),
                    ("heading", "<f8"), ("pitch", "<f8"), ("roll", "<f8"),
                    ("speed_of_sound_used", "<f8"), ("ping_start_time", "<f8"),
                    ("data_size", "u1"), ("range_resolution", "<f8"), ("n_ranges", "<u2"),
                    ("n_beams", "<u2"), ("spare", "<u4", (4,)), ("image_offset", "<u4"),
                    ("image_size", "<u4"), ("message_size", "<u4")])
_SAMPLE = {0: np.dtype("u1"), 1: np.dtype("<u2")}  # dataSize 8 / 16 bit
_SEND_GAIN = 0x04


class OculusImportConfig(StrictModel):
    """Import YAML of ``hullslam import oculus``."""

    sonar: SonarSettings = SonarSettings()
    # Version 0/1 pings: the ping rate, Hz (times = (ping id - first id) / rate_hz).
    rate_hz: float | None = Field(None, gt=0)


def ping_offsets(data: np.ndarray, path: Path) -> tuple[list[int], str | None]:
    """Byte offsets of the ping messages, and a note if the file ends inside a message."""
    offsets, o, size = [], 0, data.size
    while o + HEADER.itemsize <= size:
        head = np.frombuffer(data, HEADER, 1, o)[0]
        if head["oculus_id"] != MAGIC:
            raise HullSlamError(f"{path}: byte {o}: not an Oculus message (expected the id "
                                f"0x{MAGIC:04X}, found 0x{int(head['oculus_id']):04X})")
        end = o + HEADER.itemsize + int(head["payload_size"])
        if end > size:
            return offsets, (f"{path}: the file ends inside the message at byte {o} "
                             f"({size - o} of {end - o} bytes): truncated, that message is "
                             f"dropped")
        if head["msg_id"] == SIMPLE_PING_RESULT:
            offsets.append(o)
        o = end
    return offsets, None


def read_ping(data: np.ndarray, o: int, path: Path) -> tuple[np.void, Ping]:
    """The ping message at byte ``o``: its fixed fields and the Ping (time still 0)."""
    version = int(np.frombuffer(data, HEADER, 1, o)[0]["version"])
    layout = PING_V2 if version >= 2 else PING_V1
    where = f"{path}: ping at byte {o}"
    p = np.frombuffer(data, layout, 1, o)[0]
    n_ranges, n_beams = int(p["n_ranges"]), int(p["n_beams"])
    sample = _SAMPLE.get(int(p["data_size"]))
    if sample is None:
        raise HullSlamError(f"{where}: {8 * (int(p['data_size']) + 1)}-bit samples; 8- and "
                            f"16-bit pings are supported")
    gain_bytes = 4 if int(p["fire"]["flags"]) & _SEND_GAIN else 0
    stride = n_beams * sample.itemsize + gain_bytes
    if int(p["image_size"]) != n_ranges * stride:
        raise HullSlamError(f"{where}: imageSize {int(p['image_size'])} does not match "
                            f"{n_ranges} ranges x {stride} bytes")
    bearings = np.frombuffer(data, "<i2", n_beams, o + layout.itemsize).astype(float) / 100.0
    rows = np.frombuffer(data, np.uint8, n_ranges * stride, o + int(p["image_offset"]))
    image = rows.reshape(n_ranges, stride)[:, gain_bytes:].copy().view(sample)
    image = image.astype(sample.newbyteorder("="), copy=False)
    ranges = np.arange(n_ranges) * float(p["range_resolution"])
    ping_id = int(p["ping_id"])
    # Oculus bearings are positive to starboard: the contract's are positive to the left.
    image, bearings_left = left_to_right(image, -bearings)
    return p, Ping(0.0, image, ranges, bearings_left, f"{path.name} ping id {ping_id}",
                   float(p["fire"]["gain_percent"]))


class OculusImporter:
    """Oculus raw ping files (liboculus's format) -> recording folder."""

    name = "oculus"
    config_model = OculusImportConfig
    description = "Oculus raw ping file (SimplePingResult messages, as liboculus records them)"

    def run(self, source: Path, out: Path, config: OculusImportConfig, progress: Progress,
            base_dir: Path = Path()) -> ImportSummary:
        if source.is_dir():
            raise HullSlamError(f"{source}: a folder; give the raw ping file")
        data = np.memmap(source, dtype=np.uint8, mode="r")
        offsets, truncated = ping_offsets(data, source)
        if not offsets:
            raise HullSlamError(f"{source}: no ping messages (message id 0x23)")
        with RecordingBuilder(out, config.sonar, "oculus", source, config) as rec:
            if truncated:
                rec.notes.append(truncated)
            first_id = first_time = None
            ids = []
            for o in progress(offsets, len(offsets), "pings"):
                fields, ping = read_ping(data, o, source)
                ping_id = int(fields["ping_id"])
                if fields.dtype == PING_V2:
                    stamp = float(fields["ping_start_time"])
                elif config.rate_hz is None:
                    raise HullSlamError(
                        f"{source}: SimplePingResult version "
                        f"{int(fields['fire']['head']['version'])} pings carry no clock with a "
                        f"documented unit: give rate_hz (the sonar's ping rate) in the import "
                        f"YAML")
                else:
                    stamp = (ping_id - (ping_id if first_id is None else first_id)) \
                        / config.rate_hz
                if first_id is None:
                    first_id, first_time = ping_id, stamp
                ids.append(ping_id)
                t = stamp - first_time + config.sonar.time_offset_s
                rec.add_ping(Ping(t, ping.image, ping.ranges_m, ping.bearings_deg, ping.label,
                                  ping.gain))
            dropped = int(np.sum(np.clip(np.diff(ids) - 1, 0, None)))
            if dropped > 0:
                rec.notes.append(f"{dropped} ping(s) dropped (ping ids jump)")
            return rec.commit(config.rate_hz)
