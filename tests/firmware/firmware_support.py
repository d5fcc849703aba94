"""Helpers for talking to the host-built firmware through a real pseudo-terminal.

The simulator binary comes from ``GAITLAB_FIRMWARE_SIM`` or ``firmware/build/gaitlab-sim``; when
neither exists it is built with cmake here (never skipped).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
VECTORS = FIRMWARE / "test" / "vectors.txt"
HEADER = FIRMWARE / "lib" / "gaitlab_core" / "src" / "gaitlab" / "protocol.h"


def simulator_binary() -> Path:
    env = os.environ.get("GAITLAB_FIRMWARE_SIM")
    if env:
        return Path(env)
    binary = FIRMWARE / "build" / "gaitlab-sim"
    if not binary.exists():
        generator = ["-G", "Ninja"] if shutil.which("ninja") else []
        subprocess.run(["cmake", *generator, "-S", str(FIRMWARE), "-B", str(FIRMWARE / "build")], check=True,
                       capture_output=True, timeout=300)
        subprocess.run(["cmake", "--build", str(FIRMWARE / "build"), "--target", "gaitlab-sim"], check=True,
                       capture_output=True, timeout=600)
    return binary


class Simulator:
    """The firmware simulator on a pty, reachable at a stable symlink that survives restarts."""

    def __init__(self, binary: Path, link: Path, extra: tuple[str, ...] = ()):
        self.binary, self.link, self.extra = binary, link, extra
        self.proc: subprocess.Popen | None = None
        self.pty = ""

    def start(self) -> Simulator:
        self.proc = subprocess.Popen([str(self.binary), "--link", str(self.link), *self.extra],
                                     stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()  # "pty /dev/pts/N" once it is listening
        assert line.startswith("pty "), f"simulator did not start: {line!r}"
        self.pty = line.split()[1]
        return self

    def kill(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=5)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.kill()


def load_vectors(kind: str) -> list[list[bytes]]:
    """Rows of the shared wire vectors of one kind, C escapes decoded to bytes."""
    rows = []
    for line in VECTORS.read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        cols = [unescape(c) for c in line.split("\t")]
        if cols[0] == kind.encode():
            rows.append(cols[1:])
    return rows


def unescape(text: str) -> bytes:
    out, i = bytearray(), 0
    while i < len(text):
        c = text[i]
        if c == "\\" and i + 1 < len(text):
            n = text[i + 1]
            if n == "x":
                out.append(int(text[i + 2:i + 4], 16))
                i += 4
                continue
            out += {"r": b"\r", "n": b"\n", "t": b"\t"}.get(n, n.encode())
            i += 2
            continue
        out += c.encode()
        i += 1
    return bytes(out)
