"""An emulated chain of X-series servos that speaks Protocol 2.0.

The chain takes raw bytes off the line and returns the status packets its servos send, with
their return delays, so the same chain can sit behind the in-process `EmulatedPortHandler`
(`bmpuppet.bus.emulated_port`: fast, deterministic unit tests through the unmodified
dynamixel-sdk) or
behind a pseudo-terminal (`bmpuppet.bus.pty`) that any program opens as a serial port.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Mapping

from bmpuppet.bus import protocol
from bmpuppet.bus.control_table import BAUD_RATES, model_by_name
from bmpuppet.bus.emulated_servo import Clock, EmulatedServo
from bmpuppet.bus.fault_plan import FaultInjector, FaultPlan
from bmpuppet.bus.follower import FollowerFactory, LoadModel
from bmpuppet.bus.motor import MotorFollower
from bmpuppet.bus.servo_speed import check_voltage
from bmpuppet.bus.wire import Reply
from bmpuppet.errors import InputError

__all__ = ["EmulatedChain"]

CLEAR_MULTI_TURN = bytes([0x01, 0x44, 0x58, 0x4C, 0x22])
READ_INSTRUCTIONS = {protocol.READ, protocol.SYNC_READ, protocol.FAST_SYNC_READ,
                     protocol.BULK_READ, protocol.FAST_BULK_READ}


class EmulatedChain:
    """Servos sharing one bus; `receive` executes instruction packets and returns the replies.

    `model` names one model for all servos or maps each ID to its own (a mixed chain);
    `voltage` is the supply voltage of all (default: each model's recommended one); `follower`
    makes what moves each servo's shaft (`bmpuppet.bus.follower`), one for all or one per ID
    (each joint's own measured motor); `load`, when given, says
    what each shaft carries in the pose the chain is in, asked whenever bytes arrive.
    """

    def __init__(self, ids: Iterable[int], model: str | Mapping[int, str] = "xl430-w250",
                 clock: Clock = time.monotonic, baud: int = 1_000_000, wire_timing: bool = False,
                 voltage: float | None = None,
                 follower: FollowerFactory | Mapping[int, FollowerFactory] = MotorFollower,
                 load: LoadModel | None = None):
        ids = list(ids)
        if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= protocol.MAX_ID for i in ids):
            raise InputError(f"servo IDs must be distinct numbers 0-{protocol.MAX_ID}, got {ids}")
        names = {i: model for i in ids} if isinstance(model, str) else dict(model)
        if set(names) != set(ids):
            raise InputError(f"give a model for every servo ID {ids}, got models for {sorted(names)}")
        try:
            models = {i: model_by_name(name) for i, name in names.items()}
        except ValueError as exc:
            raise InputError(str(exc)) from None
        index = {bps: i for i, bps in BAUD_RATES.items()}.get(baud)
        if index is None:
            raise InputError(f"baud {baud} is not an X-series baud rate; "
                             f"choose one of {', '.join(map(str, BAUD_RATES.values()))}")
        self.lock = threading.RLock()
        if voltage is not None:
            for name in set(names.values()):
                check_voltage(name.strip().lower(), voltage)
        self.clock = clock
        self.faults: FaultInjector | None = None
        followers = dict(follower) if isinstance(follower, Mapping) else {i: follower for i in ids}
        if set(followers) != set(ids):
            raise InputError(f"give a follower for every servo ID {ids}, got followers for {sorted(followers)}")
        self.servos = [EmulatedServo(i, models[i], clock, index, self.lock, voltage=voltage, follower=followers[i])
                       for i in sorted(ids)]
        self.load = load
        self.line_baud = baud
        self.wire_timing = wire_timing
        self.corrupt_packets = 0
        self._reader = protocol.PacketReader()

    def servo(self, servo_id: int) -> EmulatedServo:
        """The servo whose ID register is `servo_id`; KeyError when there is none."""
        for servo in self.servos:
            if servo.servo_id == servo_id:
                return servo
        raise KeyError(f"no emulated servo with ID {servo_id}")

    def inject(self, plan: FaultPlan) -> FaultInjector:
        """Run `plan` on this chain from now on (its times count from this call)."""
        ids = {sid for sid, _ in plan.vanish} | {sid for sid, _ in plan.overload}
        unknown = sorted(ids - {s.servo_id for s in self.servos})
        if unknown:
            raise InputError(f"the fault plan names servo IDs {unknown}, which the chain does not have")
        self.faults = FaultInjector(plan, self.clock)
        return self.faults

    def receive(self, data: bytes, line_time: float | None = None) -> list[Reply]:
        """Take bytes written to the bus; return the status packets sent back, in line order.

        `line_time` (seconds, the transport's own time base) lets the packet parser drop a
        half-received packet after the line went idle, as the servo firmware does.
        """
        with self.lock:
            replies: list[Reply] = []
            self._apply_load()
            if self.faults is not None:
                self.faults.advance(self.servos)
            for packet in self._reader.feed(data, line_time):
                if isinstance(packet, protocol.Corrupt):
                    self.corrupt_packets += 1
                elif packet.instruction != protocol.STATUS:
                    replies.extend(self._execute(packet))
            return replies

    # ----- dispatch ----------------------------------------------------------------------------
    def _listening(self) -> list[EmulatedServo]:
        return [s for s in self.servos if not s.vanished and s.baud == self.line_baud]

    def _apply_load(self) -> None:
        """Hand each servo the load of the pose the chain is in now."""
        if self.load is None:
            return
        loads = self.load({s.servo_id: float(s.get("Present Position")) for s in self.servos})
        for servo in self.servos:
            servo.load = loads.get(servo.servo_id, servo.load)

    def _execute(self, packet: protocol.Packet) -> list[Reply]:
        listening = self._listening()
        for servo in listening:
            servo.update()
        broadcast = packet.servo_id == protocol.BROADCAST_ID
        addressed = [s for s in listening if broadcast or s.servo_id == packet.servo_id]
        for servo in addressed:
            servo.heard_packet()
        handler = self._HANDLERS.get(packet.instruction)
        if handler is None:
            return [] if broadcast else self._status(addressed, protocol.INSTRUCTION_ERROR, packet.instruction)
        return handler(self, packet, addressed, broadcast)

    def _status(self, servos: list[EmulatedServo], error: int, instruction: int,
                data: bytes = b"", reply_id: int | None = None) -> list[Reply]:
        """Status packets from `servos`, respecting each one's Status Return Level.

        `reply_id` is the ID the packet was addressed to, for an instruction that just changed
        the servo's ID (the servo answers to the ID it was called by).
        """
        replies = []
        for servo in servos:
            level = servo.status_return_level
            if instruction != protocol.PING and (level == 0 or (level == 1 and instruction not in READ_INSTRUCTIONS)):
                continue
            packet = protocol.build_status(servo.servo_id if reply_id is None else reply_id,
                                           servo.error_field(error), data)
            reply = self._emit(servo, packet)
            if reply is not None:
                replies.append(reply)
        return replies

    def _take_fault(self, servo: EmulatedServo) -> tuple[bool, bool, float]:
        """(drop, corrupt, delay) of the next reply: the servo's own faults, then the plan's."""
        drop, corrupt, delay = servo.take_fault()
        if self.faults is not None and not drop:
            planned_drop, planned_corrupt = self.faults.roll()
            drop, corrupt = planned_drop, corrupt or planned_corrupt
        return drop, corrupt, delay

    def _emit(self, servo: EmulatedServo, packet: bytes) -> Reply | None:
        drop, corrupt, delay = self._take_fault(servo)
        if drop:
            return None
        if corrupt:
            packet = packet[:-1] + bytes([packet[-1] ^ 0xFF])
        return Reply(servo.servo_id, packet, servo.return_delay, delay)

    def _ping(self, packet, addressed, broadcast):
        replies = []
        for servo in sorted(addressed, key=lambda s: s.servo_id):
            info = servo.model.model_number.to_bytes(2, "little") + bytes([servo.model.firmware])
            replies += self._status([servo], 0, protocol.PING, info)
        return replies

    def _read(self, packet, addressed, broadcast):
        if broadcast:
            return []
        if len(packet.params) != 4:
            return self._status(addressed, protocol.DATA_LENGTH_ERROR, protocol.READ)
        address, length = _word(packet.params, 0), _word(packet.params, 2)
        replies = []
        for servo in addressed:
            error, data = servo.read(address, length)
            replies += self._status([servo], error, protocol.READ, data)
        return replies

    def _write(self, packet, addressed, broadcast):
        if len(packet.params) < 3:
            return [] if broadcast else self._status(addressed, protocol.DATA_LENGTH_ERROR, packet.instruction)
        address, data = _word(packet.params, 0), packet.params[2:]
        replies = []
        for servo in addressed:
            called_as = servo.servo_id
            if packet.instruction == protocol.REG_WRITE:
                error = servo.register(address, data)
            else:
                error = servo.write(address, data)
            if not broadcast:
                replies += self._status([servo], error, packet.instruction, reply_id=called_as)
        return replies

    def _action(self, packet, addressed, broadcast):
        replies = []
        for servo in addressed:
            error = servo.action()
            if not broadcast:
                replies += self._status([servo], error, protocol.ACTION)
        return replies

    def _factory_reset(self, packet, addressed, broadcast):
        if len(packet.params) != 1 or (broadcast and packet.params[0] == 0xFF):
            return [] if broadcast else self._status(addressed, protocol.DATA_LENGTH_ERROR, protocol.FACTORY_RESET)
        replies = []
        for servo in addressed:
            called_as = servo.servo_id
            error = servo.factory_reset(packet.params[0])
            if not broadcast:
                replies += self._status([servo], error, protocol.FACTORY_RESET, reply_id=called_as)
        return replies

    def _reboot(self, packet, addressed, broadcast):
        replies = [] if broadcast else self._status(addressed, 0, protocol.REBOOT)
        for servo in addressed:
            servo.reboot()
        return replies

    def _clear(self, packet, addressed, broadcast):
        replies = []
        for servo in addressed:
            error = servo.clear_multi_turn() if packet.params == CLEAR_MULTI_TURN else protocol.DATA_RANGE_ERROR
            if not broadcast:
                replies += self._status([servo], error, protocol.CLEAR)
        return replies

    def _sync_read(self, packet, addressed, broadcast):
        if not broadcast or len(packet.params) < 5:
            return []
        address, length = _word(packet.params, 0), _word(packet.params, 2)
        requests = [(servo_id, address, length) for servo_id in packet.params[4:]]
        return self._gather(requests, packet.instruction == protocol.FAST_SYNC_READ, packet.instruction)

    def _bulk_read(self, packet, addressed, broadcast):
        params = packet.params
        if not broadcast or not params or len(params) % 5:
            return []
        requests = [(params[i], _word(params, i + 1), _word(params, i + 3)) for i in range(0, len(params), 5)]
        return self._gather(requests, packet.instruction == protocol.FAST_BULK_READ, packet.instruction)

    def _gather(self, requests: list[tuple[int, int, int]], fast: bool, instruction: int) -> list[Reply]:
        """Replies to a (fast) sync or bulk read: servos answer in the order they were listed."""
        by_id = {s.servo_id: s for s in self._listening()}
        if not fast:
            replies = []
            for servo_id, address, length in requests:
                servo = by_id.get(servo_id)
                if servo is not None:
                    error, data = servo.read(address, length)
                    replies += self._status([servo], error, instruction, data)
            return replies
        parts, damaged, delay, return_delay = [], [], 0.0, 0.0
        for servo_id, address, length in requests:
            servo = by_id.get(servo_id)
            if servo is None or servo.status_return_level == 0:
                break
            drop, corrupt, extra = self._take_fault(servo)
            if drop:
                break
            error, data = servo.read(address, length)
            parts.append(protocol.FastPart(servo.error_field(error), servo_id, data.ljust(length, b"\0")))
            if corrupt:
                damaged.append(len(parts) - 1)
            delay = max(delay, extra)
            return_delay = return_delay or servo.return_delay
        if not parts:
            return []
        packet = bytearray(protocol.build_fast_status(parts, [length for _, _, length in requests]))
        for index in damaged:
            crc_end = protocol.FAST_STATUS_PREFIX + sum(len(part.data) + 4 for part in parts[:index + 1])
            packet[crc_end - 1] ^= 0xFF
        return [Reply(protocol.BROADCAST_ID, bytes(packet), return_delay, delay)]

    def _sync_write(self, packet, addressed, broadcast):
        params = packet.params
        if not broadcast or len(params) < 4:
            return []
        address, length = _word(params, 0), _word(params, 2)
        stride = 1 + length
        if length == 0 or (len(params) - 4) % stride:
            return []
        by_id = {s.servo_id: s for s in self._listening()}
        for i in range(4, len(params), stride):
            servo = by_id.get(params[i])
            if servo is not None:
                servo.write(address, params[i + 1:i + stride])
        return []

    def _bulk_write(self, packet, addressed, broadcast):
        params = packet.params
        if not broadcast:
            return []
        writes, i = [], 0
        while i + 5 <= len(params):
            servo_id, address, length = params[i], _word(params, i + 1), _word(params, i + 3)
            if i + 5 + length > len(params):
                return []
            writes.append((servo_id, address, params[i + 5:i + 5 + length]))
            i += 5 + length
        if i != len(params):
            return []
        by_id = {s.servo_id: s for s in self._listening()}
        for servo_id, address, data in writes:
            if servo_id in by_id:
                by_id[servo_id].write(address, data)
        return []

    _HANDLERS = {
        protocol.PING: _ping,
        protocol.READ: _read,
        protocol.WRITE: _write,
        protocol.REG_WRITE: _write,
        protocol.ACTION: _action,
        protocol.FACTORY_RESET: _factory_reset,
        protocol.REBOOT: _reboot,
        protocol.CLEAR: _clear,
        protocol.SYNC_READ: _sync_read,
        protocol.FAST_SYNC_READ: _sync_read,
        protocol.SYNC_WRITE: _sync_write,
        protocol.BULK_READ: _bulk_read,
        protocol.FAST_BULK_READ: _bulk_read,
        protocol.BULK_WRITE: _bulk_write,
    }


def _word(data: bytes, offset: int) -> int:
    return data[offset] | (data[offset + 1] << 8)
