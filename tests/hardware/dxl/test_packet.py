"""Protocol 2.0 packets (the codec the bus and the simulator share), checked against the e-manual
and dynamixel-sdk."""

import pytest
from dynamixel_sdk import Protocol2PacketHandler
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.hardware.dxl import packet as p

SDK = Protocol2PacketHandler()


def test_crc_matches_emanual_ping_example():
    # e-manual Protocol 2.0, ping example: FF FF FD 00 01 03 00 01 | CRC 19 4E
    assert p.encode_instruction(1, p.PING) == bytes.fromhex("ffff fd00 0103 0001 194e")
    # status reply of an XM430-W210 (model 1030 = 0x0406, firmware 0x26)
    assert p.encode_status(1, 0, bytes.fromhex("0604 26")) == bytes.fromhex(
        "ffff fd00 0107 0055 0006 0426 65 5d"
    )


@given(st.binary(max_size=64))
def test_crc_equals_sdk_table(data):
    assert p.crc16(data) == SDK.updateCRC(0, list(data), len(data))


def test_stuffing_of_params_containing_header():
    params = bytes.fromhex("7400 ffff fd 10")  # address 116, data FF FF FD 10
    wire = p.encode_instruction(11, p.WRITE, params)
    # body on the wire: 03 74 00 FF FF FD FD 10, length = 8 + 2 CRC
    assert wire[5] | wire[6] << 8 == 10
    assert wire[7:-2] == bytes.fromhex("03 7400 ffff fdfd 10")
    # the SDK builds the very same bytes
    sdk_packet = [0] * 7 + [p.WRITE, *params] + [0, 0]
    sdk_packet[5], sdk_packet[6] = len(params) + 3, 0
    sdk_packet = SDK.addStuffing(sdk_packet)
    sdk_packet[:4] = list(p.HEADER)
    sdk_packet[4] = 11
    crc = SDK.updateCRC(0, sdk_packet, len(sdk_packet) - 2)
    sdk_packet[-2:] = [crc & 0xFF, crc >> 8]
    assert bytes(sdk_packet) == wire
    decoded = p.decode(wire)
    assert decoded == p.Packet(11, p.WRITE, params)
    assert decoded.size == len(wire)


@given(
    st.integers(0, 252),
    st.sampled_from([p.READ, p.WRITE, p.SYNC_WRITE, p.BULK_WRITE]),
    st.lists(st.sampled_from([0x00, 0xFF, 0xFD, 0x55, 0x01]), max_size=40).map(bytes),
)
@settings(max_examples=200)
def test_round_trip_and_stream_parse(packet_id, instruction, params):
    wire = p.encode_instruction(packet_id, instruction, params)
    assert p.decode(wire) == p.Packet(packet_id, instruction, params)
    parser = p.PacketParser()
    got = []
    for k in range(0, len(wire) * 2, 3):  # two packets, fed three bytes at a time
        got += parser.feed((wire + wire)[k : k + 3])
    assert got == [p.Packet(packet_id, instruction, params)] * 2
    assert parser.garbage == 0


def test_status_packet_round_trip_with_error_and_alert():
    wire = p.encode_status(12, p.ERR_DATA_LIMIT | p.ERR_ALERT, b"\x01\x02")
    pkt = p.decode(wire)
    assert pkt.is_status and pkt.error == 0x86 and pkt.params == b"\x01\x02"
    assert pkt.encode() == wire


def test_parser_resyncs_on_garbage_between_packets():
    a = p.encode_instruction(11, p.PING)
    b = p.encode_instruction(12, p.READ, bytes.fromhex("84000400"))
    noise = bytes.fromhex("00 ff 12 ff ff 55 fd ff ff fd fd 07")  # includes false starts
    parser = p.PacketParser()
    got = parser.feed(noise + a + noise + b + b"\xff\xff")
    assert [x.id for x in got] == [11, 12]
    assert parser.garbage == 2 * len(noise)
    assert parser.pending == 2  # a possible header start is kept


def test_parser_reports_crc_error_and_finds_packet_inside():
    good = p.encode_instruction(13, p.PING)
    bad = bytearray(p.encode_instruction(11, p.WRITE, b"\x40\x00\x01"))
    bad[-1] ^= 0x01
    parser = p.PacketParser()
    got = parser.feed(bytes(bad) + good)
    assert isinstance(got[0], p.CrcMismatch) and got[0].packet_id == 11
    assert got[1] == p.Packet(13, p.PING)
    assert parser.crc_errors == 1


def test_parser_drops_header_whose_length_swallows_the_next_packet():
    good = p.encode_instruction(14, p.PING)
    fake = p.HEADER + bytes((1, 200, 0))  # claims 200 more bytes that never come
    parser = p.PacketParser()
    assert parser.feed(fake + good) == []
    parser.expire()
    assert parser.feed(b"") == [p.Packet(14, p.PING)]


@pytest.mark.parametrize(
    "data, message",
    [
        (b"\xff\xff\xfd", "too short"),
        (b"\xff\xff\xfe\x00\x01\x03\x00\x01\x19\x4e", "bad header"),
        (b"\xff\xff\xfd\x00\x01\x04\x00\x01\x19\x4e", "length field"),
        (b"\xff\xff\xfd\x00\x01\x03\x00\x01\x19\x4f", "CRC mismatch"),
    ],
)
def test_decode_rejects_malformed(data, message):
    with pytest.raises(p.PacketError, match=message):
        p.decode(data)


def _sdk_sync_write(address, size, rows):
    """The packet dynamixel-sdk's GroupSyncWrite sends (built by the SDK's own code)."""
    params = []
    for sid, value in rows:
        params += [sid, *list((value & ((1 << (8 * size)) - 1)).to_bytes(size, "little"))]
    packet = [0] * 12 + params + [0, 0]
    packet[4] = p.BROADCAST_ID
    packet[5], packet[6] = (len(params) + 7) & 0xFF, (len(params) + 7) >> 8
    packet[7] = p.SYNC_WRITE
    packet[8:12] = [address & 0xFF, address >> 8, size, 0]
    packet = SDK.addStuffing(packet)
    packet[:4] = list(p.HEADER)
    crc = SDK.updateCRC(0, packet, len(packet) - 2)
    packet[-2:] = [crc & 0xFF, crc >> 8]
    return bytes(packet)


@given(
    st.lists(st.integers(-(1 << 31), (1 << 31) - 1), min_size=1, max_size=8),
    st.sampled_from([1, 2, 4]),
)
@settings(max_examples=200, deadline=None)
def test_prebuilt_sync_write_equals_the_sdks_packet(values, size):
    ids = list(range(11, 11 + len(values)))
    builder = p.SyncWrite(116, size, ids)
    wire = builder.build(values)
    assert wire == _sdk_sync_write(116, size, list(zip(ids, values, strict=True)))
    packet = p.decode(wire)
    assert packet.instruction == p.SYNC_WRITE and packet.id == p.BROADCAST_ID
    # the builder is reused: a second build with other values is a fresh packet
    assert builder.build([0] * len(values)) == _sdk_sync_write(116, size, [(i, 0) for i in ids])


def test_prebuilt_sync_write_stuffs_a_header_in_its_data():
    builder = p.SyncWrite(116, 4, [255, 255])
    values = [int.from_bytes(b"\xff\xff\xfd\x00", "little", signed=True), 0]
    wire = builder.build(values)
    assert b"\xff\xff\xfd\xfd" in wire[7:]
    assert wire == _sdk_sync_write(116, 4, [(255, values[0]), (255, 0)])
    with pytest.raises(p.PacketError, match="3 values for 2 ids"):
        builder.build([1, 2, 3])


def test_sync_read_request_matches_the_wire_budget():
    wire = p.encode_sync_read(132, 4, [11, 12, 13, 14, 15])
    assert len(wire) == 14 + 5  # DESIGN.md: sync read request 14 + n bytes
    packet = p.decode(wire)
    assert packet.instruction == p.SYNC_READ and packet.params == bytes.fromhex(
        "8400 0400 0b0c0d0e0f"
    )
    assert p.decode(p.encode_sync_read(132, 4, [1], fast=True)).instruction == p.FAST_SYNC_READ
