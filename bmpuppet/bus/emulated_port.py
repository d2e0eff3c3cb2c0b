"""An in-process stand-in for dynamixel-sdk's PortHandler, wired straight to an emulated chain.

dynamixel-sdk's PacketHandler and Group* classes accept any object with PortHandler's
methods, so unit tests and `run --mock` drive the emulator through the unmodified SDK with no
serial port and no waiting.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping

from bmpuppet.bus.dynamixel import DynamixelBus
from bmpuppet.bus.emulated_servo import Clock
from bmpuppet.bus.emulator import EmulatedChain
from bmpuppet.bus.fault_plan import FaultPlan
from bmpuppet.bus.follower import FollowerFactory, LoadModel
from bmpuppet.bus.motor import MotorFollower
from bmpuppet.bus.wire import HOST_BAUD_RATES, reply_schedule

SDK_LATENCY_MS = 16.0     # dynamixel_sdk.port_handler.LATENCY_TIMER, used in its timeout formula


class EmulatedPortHandler:
    """A dynamixel_sdk PortHandler look-alike wired straight to an `EmulatedChain`.

    Time on this port is simulated: replies are scheduled on a line clock that jumps to the
    next arrival (or to the timeout) instead of sleeping, so the SDK's own timeout logic runs
    unchanged but a test never waits. Timeouts use the SDK's formula, so a reply delayed
    past the SDK timeout is late here exactly as on a real port.
    """

    def __init__(self, chain: "EmulatedChain", port_name: str = "emulated"):
        self.chain = chain
        self.port_name = port_name
        self.is_open = False
        self.is_using = False
        self.baudrate = chain.line_baud
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        self._now_ms = 0.0
        self._line_free_ms = 0.0
        self._arrivals: list[tuple[float, bytes]] = []
        self._rx = bytearray()

    # ----- port lifecycle -----------------------------------------------------------------------
    def openPort(self) -> bool:
        return self.setBaudRate(self.baudrate)

    def closePort(self) -> None:
        self.is_open = False
        self._arrivals.clear()
        self._rx.clear()

    def clearPort(self) -> None:
        self._deliver()
        self._rx.clear()

    def setPortName(self, port_name: str) -> None:
        self.port_name = port_name

    def getPortName(self) -> str:
        return self.port_name

    def setBaudRate(self, baudrate: int) -> bool:
        if baudrate not in HOST_BAUD_RATES:
            return False
        self.baudrate = baudrate
        self.chain.line_baud = baudrate
        self.tx_time_per_byte = (1000.0 / baudrate) * 10.0
        self.is_open = True
        return True

    def getBaudRate(self) -> int:
        return self.baudrate

    # ----- bytes -------------------------------------------------------------------------------
    def _deliver(self) -> None:
        arrived = [item for item in self._arrivals if item[0] <= self._now_ms]
        self._arrivals = [item for item in self._arrivals if item[0] > self._now_ms]
        for _, data in arrived:
            self._rx += data

    def getBytesAvailable(self) -> int:
        self._deliver()
        return len(self._rx)

    def readPort(self, length: int) -> bytes:
        self._deliver()
        out = bytes(self._rx[:length])
        del self._rx[:length]
        return out

    def writePort(self, packet) -> int:
        if not self.is_open:
            return 0
        data = bytes(packet)
        self.chain.line_baud = self.baudrate
        wire = self.chain.wire_timing
        done_ms = self._now_ms
        if wire:
            done_ms = max(self._now_ms, self._line_free_ms) + len(data) * self.tx_time_per_byte
            self._line_free_ms = done_ms
        replies = self.chain.receive(data, line_time=self._now_ms / 1000.0)
        for arrival, reply in reply_schedule(replies, done_ms / 1000.0, self.baudrate, wire):
            self._arrivals.append((arrival * 1000.0, reply))
            self._line_free_ms = max(self._line_free_ms, arrival * 1000.0)
        self._arrivals.sort(key=lambda item: item[0])
        return len(data)

    # ----- timeouts (milliseconds, as in the SDK) -------------------------------------------------
    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self._now_ms
        self.packet_timeout = self.tx_time_per_byte * packet_length + SDK_LATENCY_MS * 2.0 + 2.0

    def setPacketTimeoutMillis(self, msec: float) -> None:
        self.packet_start_time = self._now_ms
        self.packet_timeout = msec

    def isPacketTimeout(self) -> bool:
        deadline = self.packet_start_time + self.packet_timeout
        if self._now_ms > deadline:
            self.packet_timeout = 0
            return True
        if self._arrivals and self._arrivals[0][0] <= deadline:
            self._now_ms = max(self._now_ms, self._arrivals[0][0])
            return False
        self._now_ms = deadline + 0.001
        self.packet_timeout = 0
        return True

    def getCurrentTime(self) -> float:
        return self._now_ms

    def getTimeSinceStart(self) -> float:
        return self._now_ms - self.packet_start_time


def open_emulated_bus(ids: Iterable[int], model: str | Mapping[int, str] = "xl430-w250", baud: int = 1_000_000,
                      clock: Clock = time.monotonic, voltage: float | None = None,
                      faults: FaultPlan | None = None,
                      follower: FollowerFactory | Mapping[int, FollowerFactory] = MotorFollower,
                      load: LoadModel | None = None) -> tuple[DynamixelBus, EmulatedChain]:
    """An open DynamixelBus talking in-process to a fresh emulated chain: (bus, chain).

    Used by `run --mock` (with the plan of its fault options) and tests; the bus is the real
    backend, so everything it does goes through dynamixel-sdk and the Protocol 2.0 bytes of
    the emulator. `follower` and `load` go to the chain (`EmulatedChain`).
    """
    chain = EmulatedChain(ids, model=model, clock=clock, baud=baud, voltage=voltage, follower=follower, load=load)
    if faults is not None:
        chain.inject(faults)
    bus = DynamixelBus(EmulatedPortHandler(chain), baud=baud)
    bus.open()
    return bus, chain
