"""The link's frames: each kind round trips byte for byte, a damaged frame is refused, a stream resynchronises."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from invpend.deploy.protocol import (
    Command,
    FrameError,
    Heartbeat,
    Hello,
    HelloRequest,
    Reading,
    Sample,
    StreamDecoder,
    decode,
    encode,
)

FRAMES = [HelloRequest(1), Hello(2, period=0.005, x_counts_per_m=-11904.0, theta_counts_per_rev=4096.0,
                                 theta_at_zero=0.0, command_unit="duty", command_limit=1.0),
          Sample(3), Reading(65535, 2**32 - 1, -5, 2**31 - 1, 0x1F), Command(7, -0.5, True), Heartbeat(9)]


@pytest.mark.parametrize("frame", FRAMES, ids=lambda f: type(f).__name__)
def test_every_frame_round_trips_and_has_no_zero_inside(frame):
    wire = encode(frame)
    assert wire.endswith(b"\x00") and b"\x00" not in wire[:-1]
    back = decode(wire)
    assert type(back) is type(frame)
    for name, value in vars(frame).items():
        if isinstance(value, float):
            assert math.isclose(getattr(back, name), value, rel_tol=1e-6), name  # floats go as float32
        else:
            assert getattr(back, name) == value, name


def test_the_documented_bytes_of_a_command():
    """docs/protocol.md's worked example, byte for byte."""
    assert encode(Command(0x0102, 0.5, True)).hex(" ") == "04 03 02 01 01 01 05 3f 01 82 d9 00"


@pytest.mark.parametrize("frame", FRAMES, ids=lambda f: type(f).__name__)
def test_every_single_bit_flipped_is_refused(frame):
    wire = bytearray(encode(frame))
    for i in range(len(wire) - 1):
        for bit in range(8):
            damaged = bytearray(wire)
            damaged[i] ^= 1 << bit
            with pytest.raises(FrameError):
                decode(bytes(damaged).split(b"\x00")[0])


def test_a_stream_finds_the_next_frame_after_noise_and_a_broken_frame():
    decoder = StreamDecoder()
    wire = b"\x13\x37noise\x00" + encode(Sample(4))[:5] + b"\x00" + encode(Command(5, 1.0, True))
    assert decoder.feed(wire[:7]) == []
    assert decoder.feed(wire[7:]) == [Command(5, 1.0, True)]
    assert decoder.errors == 2


@given(st.binary(max_size=80))
def test_any_bytes_give_frames_or_frame_errors_never_anything_else(data):
    try:
        decode(data)
    except FrameError:
        pass
    StreamDecoder().feed(data)
