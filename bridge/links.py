"""Device-side byte links for the virtual motor base: a pty pair or a TCP socket.

Both expose ``url`` (what the host passes to :class:`apfnav.bridge.serial_base.SerialDriveBase`),
``receive(timeout_s) -> bytes`` and ``send(data)``. Sends never block: bytes that do not
fit in the kernel buffer (nobody reading) are dropped and counted in ``tx_dropped``, like
a UART transmitting into a disconnected cable -- no unbounded queue on the device side.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
import tty

from apfnav.bridge.errors import LinkSpecError, PortError

_READ_CHUNK = 4096


class PtyLink:
    """A pseudo-terminal pair; the host opens the slave path (or ``symlink_path``).

    Parameters
    ----------
    symlink_path:
        Optional stable path: a symlink to the current slave (``/dev/pts/N``), replaced
        atomically, so a restarted device is found again on the same path.

    The device keeps its own slave descriptor open, so the host may close and reopen
    the port without the master seeing a hang-up; when the device closes, the host's
    reads fail with EIO -- the same as a USB adapter being unplugged.
    """

    def __init__(self, symlink_path: str | None = None) -> None:
        self.tx_dropped = 0
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no CR/LF translation: an 8-bit clean line
        os.set_blocking(self._master, False)
        self.slave_path = os.ttyname(self._slave)
        self.symlink_path = symlink_path
        if symlink_path is not None:
            tmp = f"{symlink_path}.{os.getpid()}.tmp"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            os.symlink(self.slave_path, tmp)
            os.replace(tmp, symlink_path)
        self._closed = False

    @property
    def url(self) -> str:
        return self.symlink_path or self.slave_path

    def receive(self, timeout_s: float) -> bytes:
        if self._closed:
            return b""
        ready, _, _ = select.select([self._master], [], [], max(timeout_s, 0.0))
        if not ready:
            return b""
        try:
            return os.read(self._master, _READ_CHUNK)
        except BlockingIOError:
            return b""
        except OSError as exc:  # EIO if every slave descriptor closed
            if exc.errno == errno.EIO:
                return b""
            raise

    def send(self, data: bytes) -> None:
        if self._closed or not data:
            return
        try:
            n = os.write(self._master, data)
        except BlockingIOError:
            n = 0
        self.tx_dropped += len(data) - n

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.symlink_path is not None:
            with contextlib.suppress(OSError):
                if os.readlink(self.symlink_path) == self.slave_path:
                    os.unlink(self.symlink_path)
        os.close(self._master)
        os.close(self._slave)


class TcpLink:
    """A TCP server on 127.0.0.1 (only) serving one host at a time.

    ``url`` is ``socket://127.0.0.1:PORT`` (pyserial's socket URL). A new connection
    replaces the current one (a host reconnecting after a half-open connection wins).

    Parameters
    ----------
    port:
        TCP port; 0 picks a free one (read it back from ``port``).
    """

    def __init__(self, port: int = 0) -> None:
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise LinkSpecError(f"tcp port must be in [0, 65535], got {port!r}")
        self.tx_dropped = 0
        self.connections = 0
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._server.bind(("127.0.0.1", port))
        except OSError as exc:
            self._server.close()
            raise PortError(exc.errno, f"cannot listen on tcp 127.0.0.1:{port}: "
                                       f"{exc.strerror}") from None
        self._server.listen(1)
        self._server.setblocking(False)
        self.port = self._server.getsockname()[1]
        self._client: socket.socket | None = None
        self._closed = False

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    @property
    def connected(self) -> bool:
        return self._client is not None

    def _drop_client(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def receive(self, timeout_s: float) -> bytes:
        if self._closed:
            return b""
        fds = [self._server] + ([self._client] if self._client is not None else [])
        ready, _, _ = select.select(fds, [], [], max(timeout_s, 0.0))
        if self._server in ready:
            try:
                conn, _ = self._server.accept()
            except BlockingIOError:
                conn = None
            if conn is not None:
                self._drop_client()
                conn.setblocking(False)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._client = conn
                self.connections += 1
            return b""
        if self._client is not None and self._client in ready:
            try:
                data = self._client.recv(_READ_CHUNK)
            except BlockingIOError:
                return b""
            except OSError:
                data = b""
            if not data:  # peer closed
                self._drop_client()
            return data
        return b""

    def send(self, data: bytes) -> None:
        if self._closed or not data:
            return
        if self._client is None:
            self.tx_dropped += len(data)
            return
        try:
            n = self._client.send(data)
        except BlockingIOError:
            n = 0
        except OSError:
            self._drop_client()
            n = 0
        self.tx_dropped += len(data) - n

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._drop_client()
        self._server.close()
