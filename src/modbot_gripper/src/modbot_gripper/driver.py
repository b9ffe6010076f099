"""PC side of the gripper link: protocol v1 over a serial port, on pyserial (thesis §5.3.6).

The same code talks to the Arduino UNO (``/dev/ttyACM0``) and to the pty emulator
(``/dev/pts/N``). Every request waits for its reply for ``timeout`` seconds and is sent again
up to ``retries`` times. The reply reader resynchronises after garbage and drops bad frames.
Every failure is a `GripperError`: a missing or vanished port, a silent or refusing gripper.

    with GripperDriver("/dev/ttyACM0") as gripper:
        gripper.command(150.0, current_threshold_a=0.5)     # close; stop on the object
        state = gripper.read_state()

Opening the port of an UNO resets the board (DTR auto-reset). The firmware then redoes its init
move before it answers, so `open` keeps pinging for ``boot_timeout`` seconds.
"""
import threading
import time
from dataclasses import asdict, dataclass

import serial

from modbot_gripper import protocol as p
from modbot_gripper.errors import GripperError

try:
    import termios
    _IO_ERRORS = (serial.SerialException, OSError, termios.error)
except ImportError:                       # not POSIX: pyserial raises only its own errors there
    _IO_ERRORS = (serial.SerialException, OSError)

_POLL_S = 0.005                           # longest wait of one read call while a reply is awaited


def _reason(error):
    """The OS's words for an I/O error: ``Input/output error`` rather than ``(5, '...')``."""
    args = error.args
    return args[1] if len(args) == 2 and isinstance(args[0], int) else str(error)


@dataclass(frozen=True)
class GripperState(p.State):
    """A `State` reply, with ``stamp``: the host's ``time.monotonic()`` when it was received."""

    stamp: float


class GripperDriver:
    """The gripper on one serial port. Use it as a context manager, or call `open` and `close`.

    ``timeout`` (s) is how long each request waits for its reply. ``retries`` is how many times
    a request whose reply is missing or corrupt is sent again. ``boot_timeout`` (s) is how long
    `open` pings before it gives up. The port is opened exclusively, so no second process can
    open it as well; several threads may share one driver.
    """

    def __init__(self, port, baud=115200, timeout=0.2, retries=2, boot_timeout=2.5):
        self.port = port
        self.baud = baud
        self.timeout = timeout
        self.retries = retries
        self.boot_timeout = boot_timeout
        self.info = None                  # the handshake's `Info`, once open
        self.decoder = p.FrameDecoder()   # its counters tell how noisy the link is
        self._serial = None
        self._lock = threading.Lock()

    # --- connection -------------------------------------------------------------------------
    def open(self):
        """Open the port and handshake (PING until INFO); return the gripper's `Info`."""
        self.close()
        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=_POLL_S,
                                         write_timeout=self.timeout, exclusive=True)
        except _IO_ERRORS as e:
            raise GripperError(f"cannot open gripper port {self.port}: {_reason(e)}") from None
        deadline = time.monotonic() + self.boot_timeout
        try:
            with self._lock:
                while True:
                    info = self._exchange(p.Ping(), p.Info, min(self.timeout, self.boot_timeout))
                    if info is not None:
                        break
                    if time.monotonic() >= deadline:
                        raise GripperError(
                            f"no INFO reply to PING from the gripper on {self.port} within "
                            f"{self.boot_timeout:g} s: is the gripper firmware running at {self.baud} baud?")
        except GripperError:
            self.close()
            raise
        if info.protocol_version != p.PROTOCOL_VERSION:
            self.close()
            raise GripperError(f"the gripper on {self.port} speaks protocol version {info.protocol_version}, "
                               f"this driver version {p.PROTOCOL_VERSION}: flash firmware/gripper/gripper.ino")
        self.info = info
        return info

    def close(self):
        """Close the port (a no-op when it is closed)."""
        if self._serial is not None:
            try:
                self._serial.close()
            except _IO_ERRORS:
                pass                      # the port is gone already: closed is what we want
            self._serial = None

    @property
    def is_open(self):
        return self._serial is not None

    def __enter__(self):
        if not self.is_open:
            self.open()
        return self

    def __exit__(self, *exc):
        self.close()

    # --- requests -----------------------------------------------------------------------------
    def command(self, angle_deg, current_threshold_a=None):
        """Drive the servo to ``angle_deg`` (0 open - 180 closed), stopping early on the current.

        ``current_threshold_a`` (A) replaces the firmware's threshold; ``None`` keeps it.
        Returns the `GripperState` with which the firmware acknowledged.
        """
        return self._request(p.Write(angle_deg, current_threshold_a))

    def home(self):
        """Drive the servo to the firmware's home angle (§5.3.6); returns the acknowledging state."""
        return self._request(p.Home())

    def read_state(self):
        """The gripper's present `GripperState`."""
        return self._request(p.Read())

    def _request(self, packet):
        p.encode(packet)                  # a value the wire cannot carry fails before anything is sent
        with self._lock:
            if self._serial is None:
                raise GripperError(f"the gripper driver for {self.port} is not open")
            for _ in range(self.retries + 1):
                state = self._exchange(packet, p.State, self.timeout)
                if state is not None:
                    return GripperState(**asdict(state), stamp=time.monotonic())
        name = type(packet).__name__.upper()
        raise GripperError(f"no STATE reply to {name} from the gripper on {self.port} within "
                           f"{self.timeout:g} s ({self.retries + 1} attempts)")

    def _exchange(self, packet, reply_type, timeout):
        """Send once and wait for a ``reply_type`` packet; ``None`` if it is missing or corrupt.

        A NACK raises: the request was received intact, and sending it again cannot help.
        """
        try:
            self._serial.reset_input_buffer()     # stale replies of earlier attempts
            self.decoder.reset()
            self._serial.write(p.encode(packet))
            deadline = time.monotonic() + timeout
            bad = self.decoder.bad_checksums
            while time.monotonic() < deadline:
                chunk = self._serial.read(max(1, self._serial.in_waiting))
                for reply in self.decoder.feed(chunk):
                    if isinstance(reply, reply_type):
                        return reply
                    if isinstance(reply, p.Nack) and reply.request_type == packet.TYPE:
                        raise GripperError(f"the gripper on {self.port} refused {type(packet).__name__.upper()} "
                                           f"{packet}: {reply.reason}")
                if self.decoder.bad_checksums != bad:
                    return None                   # the reply was corrupted: ask again at once
        except _IO_ERRORS as e:
            self.close()
            raise GripperError(f"gripper port {self.port} failed ({_reason(e)}): was it unplugged?") from None
        return None
