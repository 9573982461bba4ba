"""The reader's kernels (vsctl/logio/kernels.py) called directly, with the JIT on or off,
against independent references: the chunk framing against ``mcap``'s own reader on chunks
``mcap``'s writer wrote (and on records with every header field wider than a byte), a chunk cut
at every byte against the record boundaries worked out from the messages, and the tokenizer
against ``orjson`` and ``json``. Written for the mutants cosmic-ray made of the module that
the tests of its run let through (docs/testing.md, "Mutation testing with cosmic-ray")."""

from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from vsctl.logio import kernels as K
from vsctl.logio import schemas as S
from vsctl.logio.chunks import ChunkDamage, Part, read_chunk
from vsctl.logio.columns import compiled_columns


def frame(data: bytes) -> tuple[int, list[tuple[int, int, int, int, bytes]], int]:
    """frame_messages on ``data``: (status, (channel, sequence, log, publish, payload) per
    message, the position where it stopped)."""
    arr = np.frombuffer(data, dtype=np.uint8)
    cap = len(data) // K.MIN_MESSAGE_RECORD + 1
    out = [np.full(cap, -7, dtype=np.int64) for _ in range(6)]
    status, n, pos = K.frame_messages(arr, *out)
    chan, seq, log_t, pub_t, start, end = (a[:n].tolist() for a in out)
    rows = [(c, s, lt, pt, data[a:b]) for c, s, lt, pt, a, b in
            zip(chan, seq, log_t, pub_t, start, end, strict=True)]
    return status, rows, pos


def mcap_rows(records: bytes) -> list[tuple[int, int, int, int, bytes]]:
    """The messages of a run of records, as mcap's stream reader reads them."""
    out = []
    try:
        for r in StreamReader(io.BytesIO(records), skip_magic=True).records:
            if isinstance(r, Message):
                out.append((r.channel_id, r.sequence, r.log_time, r.publish_time,
                            bytes(r.data)))
    except EndOfFile:  # the records end without a footer
        pass
    return out


def record(channel: int, sequence: int, log_t: int, pub_t: int, payload: bytes) -> bytes:
    body = struct.pack("<HIQQ", channel, sequence, log_t, pub_t) + payload
    return struct.pack("<BQ", K.MESSAGE_OPCODE, len(body)) + body


def mcap_chunks() -> list[bytes]:
    """The records of each chunk of a file mcap's writer wrote (uncompressed chunks of about
    300 bytes, three channels, sequences, log and publish times that differ)."""
    out = io.BytesIO()
    w = Writer(out, chunk_size=300, compression=CompressionType.NONE)
    w.start()
    schema = w.register_schema("s", "jsonschema", b"{}")
    ids = [w.register_channel(f"/c{k}", "json", schema) for k in range(3)]
    for k in range(60):
        w.add_message(ids[k % 3], log_time=10**15 + 977 * k, publish_time=3 * k + 1,
                      data=b'{"k":%d,"x":[%d.5]}' % (k, -k) + b" " * (k % 4),
                      sequence=70_000 * k)
    w.finish()
    chunks = [r for r in StreamReader(io.BytesIO(out.getvalue()), emit_chunks=True).records
              if isinstance(r, Chunk)]
    assert len(chunks) > 5 and all(c.compression == "" for c in chunks)
    return [bytes(c.data) for c in chunks]


def test_chunks_mcap_wrote_frame_as_mcap_reads_them():
    chunks = mcap_chunks()
    status, rows, pos = frame(chunks[0])
    # the first chunk opens with the schema and channel records: left to the checked path
    assert (status, rows, pos) == (K.OTHER_RECORD, [], 0)
    total = 0
    for data in chunks[1:]:
        status, rows, pos = frame(data)
        assert status == K.OK and pos == len(data)
        assert rows == mcap_rows(data) and rows
        total += len(rows)
    assert total > 40


def test_every_header_field_is_read_at_its_width_and_place():
    """Values with every byte non-zero: a field read a byte short, long or shifted differs."""
    recs = [record(0xBEEF, 0xFEDCBA98, 0x7123456789ABCDEF, 0x0102030405060708, b'{"a":1}'),
            record(0x0201, 0x04030201, 0x1122334455667788, 0x7FEEDDCCBBAA9988, b""),
            record(0xFFFF, 0xFFFFFFFF, 2**63 - 1, 2**62 + 5, b"x" * 300)]
    data = b"".join(recs)
    status, rows, pos = frame(data)
    assert (status, pos) == (K.OK, len(data))
    assert rows == mcap_rows(data)
    assert rows[0] == (0xBEEF, 0xFEDCBA98, 0x7123456789ABCDEF, 0x0102030405060708, b'{"a":1}')
    assert rows[1][4] == b"" and rows[2][4] == b"x" * 300  # an empty payload is a message


def test_a_chunk_cut_at_every_byte_stops_at_the_record_it_cut():
    """Expected from the record boundaries alone: the records wholly before the cut are
    delivered; the cut record is a header cut off (fewer than 9 of its bytes) or a record
    running past the end."""
    data = mcap_chunks()[2]
    rows = mcap_rows(data)
    bounds = [0]
    for r in rows:
        bounds.append(bounds[-1] + 9 + 22 + len(r[4]))
    assert bounds[-1] == len(data)
    for cut in range(len(data)):
        whole = max(k for k, b in enumerate(bounds) if b <= cut)
        at = bounds[whole]
        status, got, pos = frame(data[:cut])
        if cut == at:
            assert (status, got, pos) == (K.OK, rows[:whole], cut), cut
        else:
            want = K.HEADER_CUT if cut - at < 9 else K.PAST_END
            assert (status, got, pos) == (want, rows[:whole], at), cut


@pytest.mark.parametrize(("length", "status"), [
    (0, K.SHORT_MESSAGE), (1, K.SHORT_MESSAGE), (21, K.SHORT_MESSAGE), (22, K.OK),
    (23, K.PAST_END), (2**63, K.PAST_END), (2**64 - 1, K.PAST_END)])
def test_a_message_record_of_each_length(length, status):
    """A message record whose length field says ``length``, 22 bytes of header following it
    and nothing else: shorter than a message header, exactly one, or past the end (a length
    with its top bit set is past the end too, however it is read)."""
    first = record(3, 4, 5, 6, b"ok")
    data = first + struct.pack("<BQ", K.MESSAGE_OPCODE, length) + struct.pack(
        "<HIQQ", 9, 8, 7, 6)
    got, rows, pos = frame(data)
    assert got == status
    if status == K.OK:
        assert rows == [(3, 4, 5, 6, b"ok"), (9, 8, 7, 6, b"")] and pos == len(data)
    else:
        assert rows == [(3, 4, 5, 6, b"ok")] and pos == len(first)


@pytest.mark.parametrize("opcode", [0x03, 0x04, 0x06, 0x01])
def test_another_record_stops_the_walk_where_it_starts(opcode):
    first = record(1, 2, 3, 4, b"{}")
    other = struct.pack("<BQ", opcode, 4) + b"abcd"
    status, rows, pos = frame(first + other + record(1, 3, 3, 4, b"{}"))
    assert (status, rows, pos) == (K.OTHER_RECORD, [(1, 2, 3, 4, b"{}")], len(first))
    # a record of another kind running past the end is reported as running past the end
    status, _, pos = frame(first + struct.pack("<BQ", opcode, 5) + b"abcd")
    assert (status, pos) == (K.PAST_END, len(first))


def test_an_empty_chunk_frames_no_message():
    assert frame(b"") == (K.OK, [], 0)


def test_each_kind_of_chunk_damage_the_kernel_finds_is_damage_named_so():
    """Through the reader's chunk decoding (its messages keyed by the kernel's status
    numbers): each status the walk stops with is its own damage, none is taken for a whole
    chunk."""
    good = record(1, 0, 5, 6, b'{"a":1}')
    cases = {"has a record header cut off at its end": good + good[:5],
             "has a record running past its end": good + good[:-1],
             "has a message record shorter than a message header":
                 good + struct.pack("<BQ", K.MESSAGE_OPCODE, 21) + bytes(21)}
    for what, data in cases.items():
        channels: dict[int, list[Part]] = {1: []}
        with pytest.raises(ChunkDamage, match=what):
            read_chunk(plain_chunk(data), None, channels, lambda s: None, lambda c: None, True)
        assert channels == {1: []}, what


def test_a_chunk_of_empty_messages_fills_the_capacity_the_reader_allots():
    """The shortest message record (31 bytes, no payload) many times: the reader's arrays,
    sized from the shortest record, hold them all."""
    data = b"".join(record(1, k, 10 + k, 20 + k, b"") for k in range(200))
    channels: dict[int, list[Part]] = {1: []}
    kept = read_chunk(plain_chunk(data), None, channels, lambda s: None, lambda c: None, True)
    [part] = channels[1]
    assert kept == 200 and part.sequence.tolist() == list(range(200))
    assert part.log_time.tolist() == [10 + k for k in range(200)]
    assert all(part.payload(k) == b"" for k in range(200))


def plain_chunk(records: bytes) -> bytes:
    """An uncompressed Chunk record's body holding ``records``."""
    return (struct.pack("<QQQI", 0, 10, len(records), zlib.crc32(records))
            + struct.pack("<I", 0) + struct.pack("<Q", len(records)) + records)


# --- the tokenizer ------------------------------------------------------------------------

def _tokenize(messages: list[bytes]) -> tuple[tuple[int, int, int, int, int], np.ndarray,
                                              np.ndarray, np.ndarray, np.ndarray]:
    """tokenize's two passes over ``messages`` (the first is the template): the checking
    pass's whole return value and its kinds, values, text and slots. The output arrays start
    filled with values the kernel never writes."""
    blob = b"".join(messages)
    lens = np.array([len(m) for m in messages], dtype=np.int64)
    ends = np.cumsum(lens)
    starts = ends - lens
    buf = np.frombuffer(blob, dtype=np.uint8)
    skel = np.zeros(len(messages[0]) + 1, dtype=np.uint8)
    none8, nonef, noneb, nonei = (np.empty(0, np.int8), np.empty(0, np.float64),
                                  np.empty(0, np.uint8), np.empty(0, np.int64))
    status, _, skel_len, nvals, _ = K.tokenize(buf, starts, ends, skel, 0, 0, none8, nonef,
                                               noneb, nonei, nonei, nonei, True)
    assert status == K.T_OK
    size = len(messages) * nvals
    kinds = np.full(size, 99, dtype=np.int8)
    values = np.full(size, -123.25)
    text = np.full(len(blob) + size + 1, 0x7E, dtype=np.uint8)  # '~'
    slots, s0, s1 = (np.full(size, -9, dtype=np.int64) for _ in range(3))
    status, stop, text_len, nslots, zero = K.tokenize(buf, starts, ends, skel, skel_len, nvals,
                                                      kinds, values, text, slots, s0, s1, False)
    return ((int(status), int(stop), int(text_len), int(nslots), int(zero)), kinds, values,
            text, slots)


def tokens(messages: list[bytes]) -> tuple[int, list[int], list[float], bytes, list[int]]:
    """tokenize's two passes over ``messages``: (status of the second pass, kinds, values, the
    text of the numbers left to orjson, their slots)."""
    (status, _, text_len, nslots, _), kinds, values, text, slots = _tokenize(messages)
    return (status, kinds.tolist(), values.tolist(), text[:text_len].tobytes(),
            slots[:nslots].tolist())


# converted in the kernel: a significand of at most 2^53 and a power of ten within ±22
CONVERTED = ["0", "-0", "7", "-12", "123", "1.5", "-0.25", "1e22", "1e-22", "-3E+22",
             "0.0000000000000000000001", "9007199254740992", "9007199254740.992e-9",
             "4.5e-21"]
# copied out as text for orjson: beyond 2^53, or a power of ten beyond ±22
AS_TEXT = ["1e23", "1e-23", "12e-24", "9007199254740993", "12345678901234567890",
           "0.1000000000000000055511151231257827", "4.9406564584124654e-324",
           "1.7976931348623157e308", "18446744073709551621", "-9.5e-300"]


@pytest.mark.parametrize("number", CONVERTED + AS_TEXT)
def test_which_numbers_the_kernel_converts_and_which_it_leaves_as_text(number):
    """A number within Clinger's fast path is converted in the kernel to the double Python's
    float() (correctly rounded) gives; any other is copied out, exactly as written, for orjson
    to convert — never converted here inexactly."""
    first = b'{"a":[1,2.5]}'
    status, kinds, values, text, slots = tokens([first, b'{"a":[1,%s]}' % number.encode()])
    assert status == K.T_OK
    assert kinds[2] == K.K_INT and values[2] == 1.0
    is_int = all(c in "-0123456789" for c in number)
    assert kinds[3] == (K.K_INT if is_int else K.K_FLOAT)
    if number in CONVERTED:
        assert (text, slots) == (b"", [])
        assert values[3] == float(number)  # "-0" is the integer 0, without a sign
        assert np.signbit(values[3]) == (number != "-0" and np.signbit(float(number)))
    else:
        assert (text, slots) == (number.encode() + b",", [3])
        assert values[3] == 0.0


def test_text_numbers_of_many_slots_are_listed_in_order():
    messages = [b'{"a":[1,2,3]}', b'{"a":[1e23,4,9007199254740993]}', b'{"a":[5,1e-30,6]}']
    status, _, values, text, slots = tokens(messages)
    assert status == K.T_OK
    assert text == b"1e23,9007199254740993,1e-30,"
    assert slots == [3, 5, 7] and values[4] == 4.0 and values[6] == 5.0 and values[8] == 6.0


def _camera_rows(valid: list[bytes]) -> list[bytes]:
    return [b'{"frame":%d,"t":%r,"tick":%d,"xs":[320,240],"valid":%s}'
            % (k, k / 30, k * 33, v) for k, v in enumerate(valid)]


@pytest.mark.parametrize("word", [b"tRue", b"trUE", b"truE", b"fAlse", b"falsE", b"nulL"])
def test_a_literal_with_a_letter_changed_is_not_taken_for_it(word):
    """Only the exact bytes of true, false and null are those literals (a byte below or above
    the right one alike)."""
    raw = _camera_rows([b"true", b"false", word, b"true"])
    assert compiled_columns(S.TOPIC_CAMERA, raw) is None
    assert compiled_columns(S.TOPIC_CAMERA, _camera_rows([b"true", b"false", b"false",
                                                          b"true"])) is not None


def _encoder_rows(texts: list[bytes]) -> list[bytes]:
    return [b'{"tick":%d,"t":%s,"counts":[%d,%d],"q":[0.5,1.5],"qd":[0.0,-0.0]}'
            % (k, t, k, -k) for k, t in enumerate(texts)]


@pytest.mark.parametrize("bad", [b"1e 5", b"1e,5", b"1e!5", b"1e*5", b"1e/5", b"1e--5",
                                 b"1e+-5", b"1 e5"])
def test_an_exponent_with_anything_but_one_sign_before_its_digits_is_not_json(bad):
    raw = _encoder_rows([b"0.5", b"1e5", bad, b"1e-5"])
    assert compiled_columns(S.TOPIC_ENCODER, raw) is None
    got = compiled_columns(S.TOPIC_ENCODER, _encoder_rows([b"0.5", b"1e5", b"1e+5", b"1e-5"]))
    assert got is not None and got["t"].tolist() == [0.5, 1e5, 1e5, 1e-5]


@pytest.mark.parametrize("cut", [b'"t":1.', b'"t":1e', b'"t":1e-', b'"t":-', b'"t":tr'])
def test_a_last_message_cut_inside_a_number_or_literal_is_left_to_the_checked_path(cut):
    """The channel's last message ends (its buffer too) where a number or a literal is not
    finished: the kernel stops there without reading past it."""
    raw = _encoder_rows([b"0.5", b"0.25", b"0.125"])
    raw[-1] = raw[-1][:raw[-1].index(b'"t":')] + cut
    assert compiled_columns(S.TOPIC_ENCODER, raw) is None


def test_a_last_message_cut_after_a_string_is_left_to_the_checked_path():
    """The last message ends (its buffer too) with a string's closing quote: whether a ':'
    follows (a key) is not read past the end."""
    status, kinds, *_ = tokens([b'{"mode":"pd-init"}', b'{"mode":"visual-servo"}',
                                b'{"mode":"pd-init"'])
    assert status == K.T_LAYOUT and kinds[:2] == [K.K_STR, K.K_STR]
    raw = _state_rows(3)
    raw[-1] = raw[-1][:raw[-1].index(b',"xsd"')]
    assert raw[-1].endswith(b'"visual-servo"')
    assert compiled_columns(S.TOPIC_STATE, raw) is None
    assert compiled_columns(S.TOPIC_STATE, _state_rows(3)) is not None


def _state_rows(n: int) -> list[bytes]:
    return [(f'{{"tick":{k},"t":{k / 1000},"mode":"visual-servo","xsd":[1.0,2.0],'
             f'"xsd_dot":[0.0,0.0],"xs_hat":[3.0,4.0],"xs_dot_hat":[0.0,0.0],'
             f'"s_sdelta":[0.0,0.0],"sq_hat":[0.0,0.0],"xr_dot":[0.0,0.0],'
             f'"theta_hat":[0.1,0.2]}}').encode() for k in range(n)]


def test_a_control_byte_outside_strings_never_stands_for_a_value():
    """The skeleton marks a value with byte 0x01: a raw 0x01 in a message, with the values
    around it shifted into the structure's places, is not that layout."""
    raw = _encoder_rows([b"0.5", b"0.25", b"0.125"])
    raw[1] = raw[1].replace(b'"counts":[1,-1]', b'"counts":[\x01-0-1]')
    assert b"\x01" in raw[1]
    assert compiled_columns(S.TOPIC_ENCODER, raw) is None
    status, *_ = tokens(raw)
    assert status == K.T_LAYOUT


def test_a_twenty_digit_integer_is_not_wrapped_around_64_bits():
    """2^64 + 5 has 20 digits: read into a 64-bit significand it would wrap to 5 (compiled);
    it is left to orjson instead, which gives the double nearest to it."""
    raw = _encoder_rows([b"0.5", b"18446744073709551621", b"0.18446744073709551621e20"])
    got = compiled_columns(S.TOPIC_ENCODER, raw)
    assert got is not None and got["t"].tolist() == [0.5, 2.0**64, 2.0**64]


def _tokenize_pass(messages: list[bytes]) -> tuple[int, int, int, int, int]:
    """tokenize's checking pass over ``messages`` against the first one's skeleton: its
    whole return value."""
    return _tokenize(messages)[0]


GOOD = b'{"a":[1,2.5],"b":true,"c":"x"}'


@pytest.mark.parametrize(("bad", "status"), [
    (b'{"a":[1,2.5],"b":tru}', K.T_SYNTAX),  # a broken literal
    (b'{"a":[1,2.],"b":true,"c":"x"}', K.T_SYNTAX),  # a point without digits
    (b'{"a":[1,2.5],"b":true,"c":"\\u0078"}', K.T_SYNTAX),  # an escape
    (b'{"a":[1,2.5,3],"b":true,"c":"x"}', K.T_LAYOUT),  # a longer array
    (b'{"a":[1,2.5],"b":true,"d":"x"}', K.T_LAYOUT),  # another key
    (b'{"a":7,"b":true,"c":"x"}', K.T_LAYOUT),  # a value where the template has a list
    (b'{"a":[1,2.5],"b":true,"c":"x"', K.T_LAYOUT),  # cut after a complete string
    (b'{"a":[1,2.5],"b":true', K.T_LAYOUT),  # cut after a complete literal
    (b'{"a":[1,2.5],"b":true,"c":"x"} ', K.T_LAYOUT),  # a byte more
])
def test_tokenize_returns_the_status_and_the_message_it_stopped_at(bad, status):
    """The documented return: (status, index of the message that stopped it, 0, 0, 0) — a
    broken token is a syntax error, a well-formed message of another layout (or one cut after
    a complete value) a layout error."""
    assert _tokenize_pass([GOOD, GOOD, bad, GOOD]) == (status, 2, 0, 0, 0)


def test_tokenize_returns_the_messages_text_length_and_slots_when_it_passes():
    messages = [GOOD, b'{"a":[1e23,2.5],"b":false,"c":"yz"}', GOOD.replace(b"2.5", b"1e-40")]
    assert _tokenize_pass(messages) == (K.T_OK, 3, len(b"1e23,1e-40,"), 2, 0)
