"""The link to a rig: frames of :mod:`invpend.deploy.protocol` over UDP (the standard library's sockets) or a serial
port (pyserial, the ``rig`` extra), one small interface for both ends.

``udp:HOST:PORT`` and ``serial:PORT@BAUD`` name a PC's link to a rig (:func:`open_link`); a rig's side (the emulator)
listens on ``udp:HOST:PORT`` or on a pseudo-terminal, ``pty``, whose other end a PC opens as a serial port
(:func:`open_rig_side`).
"""

from __future__ import annotations

import os
import select
import socket
from typing import Protocol

from invpend.deploy.protocol import MAX_FRAME, Frame, FrameError, StreamDecoder, decode, encode
from invpend.errors import InvalidValue

__all__ = ["Link", "PtyLink", "SerialLink", "UdpLink", "UdpRigSide", "open_link", "open_rig_side", "parse_link"]

LINK_FORMS = "udp:HOST:PORT or serial:PORT@BAUD"


class Link(Protocol):
    """Frames both ways; ``receive`` waits at most ``timeout`` s and gives None if nothing (whole) came."""

    @property
    def errors(self) -> int:
        """Frames that arrived broken (CRC, COBS, length): counted, never raised."""

    def send(self, frame: Frame) -> None: ...
    def receive(self, timeout: float) -> Frame | None: ...
    def close(self) -> None: ...


def parse_link(spec: str, rig_side: bool = False) -> tuple[str, tuple]:
    """(``"udp"``, (host, port)), (``"serial"``, (port, baud)) or (``"pty"``, ()) of a link's spelling; one line of
    :class:`~invpend.errors.InvalidValue` for anything else."""
    kind, _, rest = str(spec).partition(":")
    forms = "udp:HOST:PORT or pty" if rig_side else LINK_FORMS
    if kind == "udp":
        host, _, port = rest.rpartition(":")
        lowest = 0 if rig_side else 1  # a rig's side may take any free port (0)
        if not host or not port.isdigit() or not lowest <= int(port) < 65536:
            raise InvalidValue(f"--link {spec}: expected udp:HOST:PORT with a port from {lowest} to 65535")
        return "udp", (host, int(port))
    if kind == "serial" and not rig_side:
        port, _, baud = rest.rpartition("@")
        if not port or not baud.isdigit() or int(baud) <= 0:
            raise InvalidValue(f"--link {spec}: expected serial:PORT@BAUD, a baud rate such as 921600")
        return "serial", (port, int(baud))
    if spec == "pty" and rig_side:
        return "pty", ()
    raise InvalidValue(f"--link {spec}: expected {forms}")


class _Datagrams:
    """One frame a datagram: what UDP links share."""

    sock: socket.socket
    _errors: int = 0

    @property
    def errors(self) -> int:
        return self._errors

    def _read(self, timeout: float) -> tuple[Frame | None, tuple | None]:
        ready, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        if not ready:
            return None, None
        try:
            data, peer = self.sock.recvfrom(MAX_FRAME * 4)
        except (ConnectionRefusedError, ConnectionResetError):  # a datagram earlier went to a closed port
            return None, None
        try:
            return decode(data), peer
        except FrameError:
            self._errors += 1
            return None, peer

    def close(self) -> None:
        self.sock.close()


class UdpLink(_Datagrams):
    """A PC's link to a rig at ``host:port``."""

    def __init__(self, host: str, port: int):
        try:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.connect((host, port))
        except OSError as e:
            raise InvalidValue(f"--link udp:{host}:{port}: {e.strerror or e}") from None

    def send(self, frame: Frame) -> None:
        try:
            self.sock.send(encode(frame))
        except (ConnectionRefusedError, ConnectionResetError):  # nobody listens (yet): as a frame lost
            pass

    def receive(self, timeout: float) -> Frame | None:
        return self._read(timeout)[0]


class UdpRigSide(_Datagrams):
    """A rig's side on UDP: listens on ``host:port`` and answers whoever sent last."""

    def __init__(self, host: str, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as e:
            self.sock.close()
            raise InvalidValue(f"cannot listen on udp:{host}:{port}: {e.strerror or e}") from None
        self.peer: tuple | None = None
        self.where = f"udp:{host}:{self.sock.getsockname()[1]}"

    def send(self, frame: Frame) -> None:
        if self.peer is not None:
            try:
                self.sock.sendto(encode(frame), self.peer)
            except OSError:
                pass

    def receive(self, timeout: float) -> Frame | None:
        frame, peer = self._read(timeout)
        if peer is not None:
            self.peer = peer
        return frame


class _Stream:
    """Frames over a byte stream: COBS frames split at zeros."""

    def __init__(self) -> None:
        self._decoder = StreamDecoder()
        self._frames: list[Frame] = []

    @property
    def errors(self) -> int:
        return self._decoder.errors

    def _take(self, data: bytes) -> None:
        self._frames.extend(self._decoder.feed(data))


class SerialLink(_Stream):
    """A PC's link to a rig on a serial port (pyserial): a USB-serial adapter, a board's own USB, a pseudo-terminal."""

    def __init__(self, port: str, baud: int):
        super().__init__()
        try:
            import serial
        except ImportError:
            raise InvalidValue("a serial link needs pyserial: pip install 'invpend[rig]'") from None
        try:
            self._port = serial.Serial(port, baud, timeout=0, write_timeout=0.05)
        except (serial.SerialException, ValueError, OSError) as e:
            raise InvalidValue(f"--link serial:{port}@{baud}: {e}") from None
        self._fd = self._port.fileno()

    def send(self, frame: Frame) -> None:
        self._port.write(encode(frame))

    def receive(self, timeout: float) -> Frame | None:
        if not self._frames:
            ready, _, _ = select.select([self._fd], [], [], max(timeout, 0.0))
            if ready:
                self._take(self._port.read(self._port.in_waiting or 1))
        return self._frames.pop(0) if self._frames else None

    def close(self) -> None:
        self._port.close()


class PtyLink(_Stream):
    """A rig's side on a pseudo-terminal: :attr:`path` is the serial port a PC opens (``serial:PATH@BAUD``)."""

    def __init__(self) -> None:
        import pty
        import tty

        super().__init__()
        self._master, slave = pty.openpty()
        tty.setraw(slave)  # bytes as they are: no echo, no line discipline
        self.path = os.ttyname(slave)
        self._slave = slave  # kept open, so that the master reads nothing but the PC's bytes when it closes its end
        os.set_blocking(self._master, False)
        self.where = f"serial:{self.path}@921600"

    def send(self, frame: Frame) -> None:
        try:
            os.write(self._master, encode(frame))
        except (BlockingIOError, OSError):  # nobody reads: the frame is lost, as on a wire
            pass

    def receive(self, timeout: float) -> Frame | None:
        if not self._frames:
            ready, _, _ = select.select([self._master], [], [], max(timeout, 0.0))
            if ready:
                try:
                    self._take(os.read(self._master, 4096))
                except (BlockingIOError, OSError):
                    pass
        return self._frames.pop(0) if self._frames else None

    def close(self) -> None:
        for fd in (self._master, self._slave):
            os.close(fd)


def open_link(spec: str) -> Link:
    """The PC's link of ``spec`` (:func:`parse_link`)."""
    kind, where = parse_link(spec)
    link: Link = UdpLink(*where) if kind == "udp" else SerialLink(*where)
    return link


def open_rig_side(spec: str) -> UdpRigSide | PtyLink:
    """A rig's side of ``spec``: ``udp:HOST:PORT`` (port 0: any free one) or ``pty``."""
    kind, where = parse_link(spec, rig_side=True)
    return UdpRigSide(*where) if kind == "udp" else PtyLink()
