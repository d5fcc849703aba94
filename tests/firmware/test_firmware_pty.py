"""The host-built firmware over a real pseudo-terminal: the shared wire vectors, garbage, the watchdog."""

from __future__ import annotations

import os
import signal
import time

import pytest
import serial
from firmware_support import load_vectors

HELLO_RETURN = b"2;\r\n"


def exchange(port: serial.Serial, request: bytes, expected_len: int, timeout_s: float = 2.0) -> bytes:
    """Send ``request`` then ``hello``; return what came back before the hello's answer."""
    port.write(request + b"1;")
    got, deadline = b"", time.monotonic() + timeout_s
    while time.monotonic() < deadline and not (len(got) >= expected_len + 4 and got.endswith(HELLO_RETURN)):
        got += port.read(max(1, port.in_waiting))
    assert got.endswith(HELLO_RETURN), f"no answer to hello after {request!r}: {got!r}"
    return got[:-len(HELLO_RETURN)]


@pytest.fixture
def port(sim):
    with serial.Serial(str(sim.link), 115200, timeout=0.05) as handle:
        yield handle


@pytest.mark.parametrize("row", load_vectors("exchange"), ids=lambda r: r[0][:40].decode("latin-1"))
def test_fresh_board_answers_the_shared_vectors(port, row):
    request, reply = row
    assert exchange(port, request, len(reply)) == reply


def read_for(port: serial.Serial, seconds: float) -> bytes:
    got, deadline = b"", time.monotonic() + seconds
    while time.monotonic() < deadline:
        got += port.read(max(1, port.in_waiting))
    return got


def test_random_garbage_is_answered_and_the_board_still_works(port):
    garbage = os.urandom(2000).replace(b";", b"") + b";"
    port.write(garbage)
    # The board takes the garbage at the link's 115200 baud (0.17 s, longer on a busy machine) and
    # drops what overflows its buffer, perhaps the final ; too: end the message again, as the host's
    # resync does, until a hello gets its answer. (A fixed wait of 0.3 s failed on a loaded machine.)
    answered, deadline = b"", time.monotonic() + 10.0
    while not answered.endswith(HELLO_RETURN):
        assert time.monotonic() < deadline, f"no answer to hello after garbage: {answered[-200:]!r}"
        port.write(b";1;")
        answered += read_for(port, 0.3)
    assert b"0,-1," in answered      # the garbage was answered with an error
    assert exchange(port, b"", 0) == b""
    assert exchange(port, b"11;", 30).startswith(b"12,gaitlab-fw,3,")


def test_over_long_tail_is_never_executed(port):
    # With a 64-byte buffer the tail "3,0,20" would run as a command; here it must not.
    reply = exchange(port, b"1" * 300 + b"3,0,20;" + b"9,0;", 60)
    assert reply.startswith(b"0,-1,1,message too long")
    assert reply.endswith(b"10,0;\r\n")
    assert b"set_servo" not in reply


def test_watchdog_fires_when_the_host_goes_silent_and_the_legs_rest(port):
    assert exchange(port, b"26,200;", 12) == b"13,26,200;\r\n"
    port.write(b"3,1,70;")
    time.sleep(0.6)
    got = port.read(port.in_waiting or 1)
    assert got.startswith(b"28,"), got
    assert 200 <= int(got[3:got.index(b";")]) < 600
    time.sleep(0.5)
    assert port.read(port.in_waiting or 1) == b""  # at rest the watchdog stays quiet


def test_board_plays_on_its_own_clock(port):
    request = b"26,5000;14,2,0,1;15,0,90,90,80,80;16,21525;"  # a long watchdog: pings may lag on a busy machine
    assert exchange(port, request, 40).endswith(b"13,16,2;\r\n")
    port.write(b"17,10,10000,1;")
    got, deadline = b"", time.monotonic() + 5
    while not any(m.startswith(b"19,") for m in got.split(b";\r\n")) and time.monotonic() < deadline:
        got += port.read(max(1, port.in_waiting))  # waits up to 50 ms
        port.write(b"27;")
    messages = got.split(b";\r\n")
    samples = [m for m in messages if m.startswith(b"18,")]
    done = [int(field) for field in next(m for m in messages if m.startswith(b"19,")).split(b",")[1:]]
    played, skipped = done[1], done[5]
    # A stall of this (shared) machine may make the board skip a late step rather than play two
    # back to back; then the step is missing from the samples and counted as skipped, never lost.
    steps = [int(s.split(b",")[2]) for s in samples]
    assert played + skipped == 20 and skipped <= 2, got
    assert len(samples) == played and steps == sorted(set(steps)) and steps[0] == 0, got
    assert int(samples[-1].split(b",")[5]) <= skipped, got
    lateness_us = [int(s.split(b",")[1]) - 10000 * int(s.split(b",")[2]) for s in samples]
    assert sorted(lateness_us)[10] < 1000, lateness_us  # median: the board's 0.2 ms loop
    assert all(0 <= late < 20000 for late in lateness_us), lateness_us


def test_a_stalled_board_skips_the_late_steps_and_counts_them(port, sim):
    assert exchange(port, b"26,5000;14,2,0,1;15,0,90,90,80,80;16,21525;", 40).endswith(b"13,16,2;\r\n")
    port.write(b"17,10,10000,1;")
    time.sleep(0.05)
    sim.proc.send_signal(signal.SIGSTOP)  # the board's loop blocks for 45 ms: four or five steps late
    time.sleep(0.045)
    sim.proc.send_signal(signal.SIGCONT)
    got, deadline = b"", time.monotonic() + 5
    while b"\n19," not in got and time.monotonic() < deadline:
        got += port.read(max(1, port.in_waiting))
        port.write(b"27;")
    messages = got.split(b";\r\n")
    done = [int(field) for field in next(m for m in messages if m.startswith(b"19,")).split(b",")[1:]]
    steps = [int(m.split(b",")[2]) for m in messages if m.startswith(b"18,")]
    played, skipped = done[1], done[5]
    assert skipped >= 3 and played + skipped == 20, got  # late steps are skipped, not played back to back
    assert len(steps) == played and len(set(range(20)) - set(steps)) == skipped, got
