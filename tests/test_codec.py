"""The hot-message codec against pymavlink (the reference), and against bad input.

Also the shared scalings and units (ISA, PX4 map projection) the codec's users need.
"""

from __future__ import annotations

import inspect
import math
import random
import struct

import pytest
from pymavlink.dialects.v20 import common as mav

from mavshared import codec, scaling, units

F32 = struct.Struct("<f")


def f32(x: float) -> float:
    return F32.unpack(F32.pack(x))[0]


def rnd_value(rng: random.Random, ftype: str, zero_p: float) -> float | int:
    if rng.random() < zero_p:
        return 0
    if ftype == "float":
        return f32(rng.uniform(-1e4, 1e4))
    bits = int(ftype.removeprefix("u").removeprefix("int").removesuffix("_t"))
    if ftype.startswith("u"):
        return rng.randrange(0, 2**bits)
    return rng.randrange(-(2 ** (bits - 1)), 2 ** (bits - 1))


def random_fields(cls: type, rng: random.Random, zero_p: float) -> list:
    """Random values for a pymavlink message class, in its ``fieldnames`` order."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    out = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        n = lengths[name]
        if n:
            out.append([rnd_value(rng, ftype, zero_p) for _ in range(n)])
        else:
            out.append(rnd_value(rng, ftype, zero_p))
    return out


HOT = sorted(codec.HOT_SPECS)


def pymav_frames(cls: type, values_list: list[list], sysid: int, compid: int) -> list[bytes]:
    m = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    out = []
    for values in values_list:
        out.append(cls(*values).pack(m))
        m.seq = (m.seq + 1) % 256
    return out


@pytest.mark.parametrize("msgid", HOT)
@pytest.mark.parametrize("zero_p", [0.0, 0.5, 0.95, 1.0])
def test_bytes_identical_to_pymavlink(msgid: int, zero_p: float) -> None:
    cls = mav.mavlink_map[msgid]
    rng = random.Random(msgid * 100 + int(zero_p * 100))
    values = [random_fields(cls, rng, zero_p) for _ in range(300)]  # seq wraps past 255
    enc = codec.Encoder(7, 42)
    method = getattr(enc, cls.msgname.lower())
    ours = [method(*v) for v in values]
    assert ours == pymav_frames(cls, values, 7, 42)
    if zero_p == 1.0:  # all zero: the payload truncates to one byte
        assert all(len(f) == codec.HEADER_LEN_V2 + 1 + codec.CRC_LEN for f in ours)


@pytest.mark.parametrize("msgid", HOT)
def test_encoder_signatures_are_pymavlinks(msgid: int) -> None:
    """The hot methods are written out (compiled); their arguments are pymavlink's, in order."""
    cls = mav.mavlink_map[msgid]
    params = list(inspect.signature(getattr(codec.Encoder, cls.msgname.lower())).parameters)
    assert params == ["self", *cls.fieldnames]


def test_keywords_and_short_arrays() -> None:
    enc = codec.Encoder(1, 1)
    a = enc.hil_actuator_controls(time_usec=5, controls=(0.1, 0.2, 0.3, 0.4), mode=128, flags=1)
    b = mav.MAVLink_hil_actuator_controls_message(5, [0.1, 0.2, 0.3, 0.4] + [0.0] * 12, 128, 1)
    assert a == b.pack(mav.MAVLink(None, 1, 1))
    with pytest.raises(ValueError):
        enc.hil_actuator_controls(0, [0.0] * 17, 0, 0)
    hb = enc.heartbeat(type=2, autopilot=12, base_mode=0, custom_mode=0, system_status=3)
    (msg,) = codec.Decoder().feed(hb)
    assert msg.mavlink_version == 3 and msg.seq == 1


def test_trailing_zero_truncation_of_extensions() -> None:
    # HIL_SENSOR's last wire field is the extension `id`; zero `id` and zero
    # `fields_updated` must truncate exactly as pymavlink does, and decode back.
    enc = codec.Encoder(1, 25)
    frame = enc.hil_sensor(1, 0.0, 0.0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    full = codec.HOT_SPECS[codec.MSG_HIL_SENSOR].max_len
    assert frame[1] < full
    (msg,) = codec.Decoder().feed(frame)
    assert msg.zacc == f32(-9.8) and msg.fields_updated == 0 and msg.id == 0


@pytest.mark.parametrize("msgid", HOT)
def test_decodes_pymavlink_frames_like_pymavlink(msgid: int) -> None:
    cls = mav.mavlink_map[msgid]
    rng = random.Random(msgid)
    values = [random_fields(cls, rng, 0.3) for _ in range(100)]
    frames = pymav_frames(cls, values, 3, 9)
    dec = codec.Decoder()
    ref = mav.MAVLink(None)
    for frame in frames:
        (ours,) = dec.feed(frame)
        theirs = ref.decode(bytearray(frame))
        assert (ours.msgid, ours.sysid, ours.compid, ours.seq) == (
            msgid, 3, 9, theirs.get_seq())
        assert ours.get_type() == theirs.get_type()
        for name in cls.fieldnames:
            ov, tv = getattr(ours, name), getattr(theirs, name)
            assert (list(ov) if isinstance(ov, tuple) else ov) == tv, name
    assert dec.stats.hot == 100 and dec.stats.dropped == 0 and dec.stats.seq_lost == 0


NUMERIC = sorted(m for m in mav.mavlink_map
                 if m not in codec.HOT_SPECS and codec.numeric_layout(m) is not None)


def test_numeric_tables_cover_the_gcs_telemetry_and_leave_the_rest_to_pymavlink() -> None:
    names = {mav.mavlink_map[m].msgname for m in NUMERIC}
    assert {"ATTITUDE", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED",
            "VFR_HUD", "ATTITUDE_TARGET", "GPS_RAW_INT", "SYS_STATUS"} <= names
    # a char array, a double, a field named as the tuples' header: pymavlink's
    assert not {"DEBUG_VECT", "NAMED_VALUE_FLOAT", "STATUSTEXT", "MISSION_ITEM"} & names
    (m,) = codec.Decoder(numeric=True).feed(
        mav.MAVLink_debug_vect_message(b"v", 1, 0.5, 0.0, 0.0).pack(mav.MAVLink(None, 1, 1)))
    assert m.get_type() == "DEBUG_VECT" and not isinstance(m, tuple)


@pytest.mark.parametrize("msgid", NUMERIC)
def test_numeric_decoder_reads_pymavlink_frames_as_pymavlink_and_logs_the_same_json(
        msgid: int) -> None:
    """``Decoder(numeric=True)`` (the flight log's writer) decodes any message of numbers by
    the tables: the same values as pymavlink's decode, header ids included, payloads cut
    by MAVLink 2's trailing-zero truncation too, and the same JSON in the log."""
    from fomav.log.writer import _message_dict, dumps

    cls = mav.mavlink_map[msgid]
    rng = random.Random(msgid)
    values = [random_fields(cls, rng, p) for p in (0.0, 0.3, 0.9, 1.0) * 10]
    dec, ref = codec.Decoder(numeric=True), mav.MAVLink(None)
    for frame in pymav_frames(cls, values, 3, 9):
        (ours,) = dec.feed(frame)
        theirs = ref.decode(bytearray(frame))
        assert isinstance(ours, tuple) and ours.get_type() == theirs.get_type()
        assert (ours.sysid, ours.compid, ours.seq) == (3, 9, theirs.get_seq())
        for name in cls.fieldnames:
            ov, tv = getattr(ours, name), getattr(theirs, name)
            assert (list(ov) if isinstance(ov, tuple) else ov) == tv, name
        fields = tuple(cls.fieldnames)
        assert dumps(_message_dict(ours, fields)) == dumps(_message_dict(theirs, fields))
    assert dec.stats.hot == len(values) and dec.stats.dropped == 0


def test_other_messages_go_through_pymavlink_and_share_sequence() -> None:
    enc = codec.Encoder(1, 1)
    dgram = (
        enc.heartbeat(6, 8, 0, 0, 0)
        + enc.encode(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        + enc.encode(mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 2.5, 9))
        + enc.hil_gps(1, 3, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11)
    )
    out = codec.Decoder().feed(dgram)
    assert [m.get_type() for m in out] == ["HEARTBEAT", "COMMAND_LONG", "PARAM_SET", "HIL_GPS"]
    assert [m.get_seq() for m in out] == [0, 1, 2, 3]
    assert out[1].command == 400 and out[2].param_id == "MIS_TAKEOFF_ALT"


def test_pure_python_crc_matches_fastcrc() -> None:
    rng = random.Random(1)
    for n in (0, 1, 7, 60, 280):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert codec._mcrf4xx_py(data, 0xFFFF) == mav._x25crc_slow(data).crc


# --- bad input -------------------------------------------------------------------------

def good_frame(enc: codec.Encoder) -> bytes:
    return enc.hil_sensor(10, 1.0, 2.0, -9.8, 0.1, 0.2, 0.3, 0.2, 0.0, 0.4, 1013.0, 0, 10, 20,
                          0x1FFF, 0)


def test_each_kind_of_bad_frame_is_counted_once() -> None:
    enc = codec.Encoder(1, 25)
    good = good_frame(enc)
    cases: dict[str, bytes] = {}
    flipped = bytearray(good)
    flipped[15] ^= 0x40
    cases["bad_crc"] = bytes(flipped)
    cases["truncated"] = good[:-3]
    m1 = mav.MAVLink(None, 1, 1)
    hb1 = mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
    cases["mavlink1"] = hb1.pack(m1, force_mavlink1=True)
    unknown = bytearray(good)
    unknown[7:10] = (0xFF, 0xFF, 0xFE)  # msgid 0xFEFFFF: no such message
    cases["unknown_id"] = bytes(unknown)
    cases["foreign_sysid"] = codec.Encoder(99, 1).heartbeat(6, 8, 0, 0, 0)
    signer = mav.MAVLink(None, 1, 1)
    signer.signing.secret_key = bytes(32)
    signer.signing.sign_outgoing = True
    signer.signing.link_id = 0
    signer.signing.timestamp = 1
    cases["signed"] = mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(signer)
    flags = bytearray(good)
    flags[2] = 0x02  # an incompat flag nobody knows; fix the CRC so only the flag is wrong
    crc = codec.mcrf4xx(bytes(flags[1:-2]) + bytes((108,)), 0xFFFF)
    flags[-2:] = struct.pack("<H", crc)
    cases["bad_flags"] = bytes(flags)
    cases["garbage_bytes"] = bytes([0x00, 0x11, 0x22])
    for counter, bad in cases.items():
        dec = codec.Decoder(accept_sysids={1})
        out = dec.feed(bad)
        expected = 3 if counter == "garbage_bytes" else 1
        assert out == [] and getattr(dec.stats, counter) == expected, (counter, dec.stats)
        others = {k: v for k, v in dec.stats.as_dict().items() if v and k != "datagrams"}
        if counter == "bad_crc":  # resync scans the rest of the bad frame as garbage
            others.pop("garbage_bytes", None)
        assert others == {counter: expected}, (counter, dec.stats)
        # followed by a good frame in the same datagram, the good frame still decodes
        dec = codec.Decoder(accept_sysids={1})
        out = dec.feed(bad + good)
        assert [m.msgid for m in out] == [codec.MSG_HIL_SENSOR], (counter, dec.stats)


def test_sequence_gaps_are_counted_per_sender() -> None:
    a, b = codec.Encoder(1, 1), codec.Encoder(1, 25)
    dec = codec.Decoder()
    frames_a = [a.heartbeat(6, 8, 0, 0, 0) for _ in range(10)]
    frames_b = [b.heartbeat(6, 8, 0, 0, 0) for _ in range(10)]
    for i in range(10):
        if i not in (3, 4, 7):
            dec.feed(frames_a[i])
        dec.feed(frames_b[i])
    assert dec.stats.seq_lost == 3


def test_random_and_mutated_datagrams_never_raise_and_are_accounted() -> None:
    rng = random.Random(1234)
    enc = codec.Encoder(1, 25)
    dec = codec.Decoder(accept_sysids={1})
    valid_sent = 0
    decoded = 0
    for i in range(10_000):
        kind = i % 5
        if kind == 0:  # pure random bytes
            dgram = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
        elif kind == 1:  # a valid frame with random byte mutations
            frame = bytearray(good_frame(enc))
            for _ in range(rng.randrange(1, 4)):
                frame[rng.randrange(len(frame))] = rng.randrange(256)
            dgram = bytes(frame)
        elif kind == 2:  # truncated at a random point
            frame = good_frame(enc)
            dgram = frame[: rng.randrange(len(frame))]
        elif kind == 3:  # a flood: several valid frames in one datagram
            k = rng.randrange(1, 6)
            dgram = b"".join(good_frame(enc) for _ in range(k))
            valid_sent += k
        else:  # random bytes with STX markers sprinkled in
            dgram = bytes(rng.choice((0xFD, 0xFE, rng.randrange(256))) for _ in range(64))
        out = dec.feed(dgram)
        decoded += len(out)
        if kind == 3:
            assert len(out) == k
    st = dec.stats
    assert st.datagrams == 10_000
    # every valid frame sent whole decoded; mutated ones very rarely survive the CRC
    assert valid_sent <= decoded <= valid_sent + 30
    assert st.bad_crc > 1000 and st.truncated > 1000 and st.garbage_bytes > 100_000


def test_pure_garbage_counts_bytes_exactly() -> None:
    rng = random.Random(5)
    data = bytes(b for b in (rng.randrange(256) for _ in range(5000)) if b not in (0xFD, 0xFE))
    dec = codec.Decoder()
    assert dec.feed(data) == []
    assert dec.stats.garbage_bytes == len(data) and dec.stats.dropped == len(data)


# --- scalings and units ----------------------------------------------------------------

def test_scalings_round_and_saturate() -> None:
    assert scaling.deg_to_degE7(47.3977419) == 473977419
    assert scaling.m_to_mm(488.123) == 488123
    assert scaling.mps_to_cmps_i16(-1.234) == -123
    assert scaling.mps_to_cmps_i16(1e6) == scaling.INT16_MAX
    assert scaling.mps2_to_mG(-units.G0) == -1000
    assert scaling.rad_to_cdeg_heading(-math.pi / 2) == 27000
    assert scaling.gps_yaw_cdeg(0.0) == 36000
    assert scaling.clamp_int(float("nan"), 0, 10) == 0


def test_isa_round_trip_and_known_values() -> None:
    assert units.isa_pressure(0.0) == pytest.approx(101325.0)
    assert units.isa_pressure(1000.0) == pytest.approx(89874.6, abs=1.0)  # ICAO table
    for h in (-100.0, 0.0, 488.0, 3000.0):
        assert units.isa_altitude(units.isa_pressure(h)) == pytest.approx(h, abs=1e-6)


def test_map_projection_round_trip_and_scale() -> None:
    proj = units.MapProjection(47.397742, 8.545594)
    for n, e in ((0.0, 0.0), (100.0, -50.0), (-2000.0, 3000.0)):
        lat, lon = proj.reproject(n, e)
        n2, e2 = proj.project(lat, lon)
        assert (n2, e2) == pytest.approx((n, e), abs=1e-6)
    lat, _ = proj.reproject(1000.0, 0.0)
    assert (lat - 47.397742) * math.pi / 180 * units.EARTH_RADIUS == pytest.approx(1000.0, rel=1e-9)
