"""Log blocks as the firmware runs them (log.c, protocol version >= 4), port 5.

Channel 1 (settings), each answered with ``[command, block id, error]``:
``[6, id, (type, var id: uint16)...]`` CREATE_BLOCK_V2, ``[7, ...]`` APPEND_BLOCK_V2,
``[3, id, period / 10 ms]`` START, ``[4, id]`` STOP, ``[2, id]`` DELETE, ``[5]`` RESET. A
variable's type byte holds the fetch type in its low nibble (log.h codes). Channel 2 (data):
``[block id, timestamp: 24-bit ms, values in their fetch types...]`` every period.
"""

from __future__ import annotations

import errno
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from models.plant.firmware_toc import LOG_TYPES, STRUCT_OF, Variable

CMD_DELETE, CMD_START, CMD_STOP, CMD_RESET = 2, 3, 4, 5
CMD_CREATE_V2, CMD_APPEND_V2 = 6, 7
_CTYPE_OF = {code: name for name, code in LOG_TYPES.items()}
_INT_RANGE = {"<B": (0, 255), "<H": (0, 65535), "<L": (0, 2**32 - 1), "<b": (-128, 127),
              "<h": (-32768, 32767), "<i": (-(2**31), 2**31 - 1)}  # fmt: skip


@dataclass
class _Block:
    variables: list[tuple[str, str]] = field(default_factory=list)  # (full name, struct)
    period_s: float = 0.0
    next_s: float = 0.0
    running: bool = False


def pack_value(fmt: str, value: float) -> bytes:
    """``value`` in a log fetch type (integers rounded and saturated)."""
    if fmt in _INT_RANGE:
        lo, hi = _INT_RANGE[fmt]
        return struct.pack(fmt, int(min(max(round(value), lo), hi)))
    return struct.pack(fmt, value)


class LogBlocks:
    """The log blocks of one emulated firmware over the log TOC ``toc``."""

    def __init__(self, toc: Sequence[Variable]) -> None:
        self.toc = list(toc)
        self.blocks: dict[int, _Block] = {}

    def settings(self, data: bytes, now_s: float) -> bytes:
        """The reply to a channel-1 command."""
        cmd = data[0]
        ident = data[1] if len(data) > 1 else 0
        if cmd == CMD_RESET:
            self.blocks.clear()
            return bytes([cmd, 0, 0])
        if cmd in (CMD_CREATE_V2, CMD_APPEND_V2):
            if cmd == CMD_CREATE_V2 and ident in self.blocks:
                return bytes([cmd, ident, errno.EEXIST])
            block = self.blocks.setdefault(ident, _Block())
            return bytes([cmd, ident, self._add(block, data[2:])])
        block = self.blocks.get(ident)
        if block is None:
            return bytes([cmd, ident, errno.ENOENT])
        if cmd == CMD_START and len(data) > 2:
            block.period_s = max(data[2], 1) * 0.01
            block.next_s = now_s + block.period_s
            block.running = True
        elif cmd == CMD_STOP:
            block.running = False
        elif cmd == CMD_DELETE:
            del self.blocks[ident]
        else:
            return bytes([cmd, ident, errno.ENOEXEC])
        return bytes([cmd, ident, 0])

    def _add(self, block: _Block, spec: bytes) -> int:
        if len(spec) % 3:
            return errno.EINVAL
        for k in range(0, len(spec), 3):
            kind = spec[k]
            (var,) = struct.unpack("<H", spec[k + 1 : k + 3])
            ctype = _CTYPE_OF.get(kind & 0x0F)
            if var >= len(self.toc) or ctype is None:
                return errno.ENOENT
            block.variables.append((self.toc[var].full_name, STRUCT_OF[ctype]))
        return 0

    def next_due_s(self) -> float:
        """When the next running block is due [s on the emulator's clock]; inf when none runs."""
        return min((b.next_s for b in self.blocks.values() if b.running), default=float("inf"))

    def due(self, now_s: float, values: Mapping[str, float], boot_s: float) -> list[bytes]:
        """The channel-2 payloads of every running block due at ``now_s``."""
        out = []
        stamp = int((now_s - boot_s) * 1000.0) & 0xFFFFFF
        for ident, block in self.blocks.items():
            if not block.running or now_s < block.next_s:
                continue
            block.next_s += block.period_s
            if block.next_s < now_s:  # fell behind (no transaction for a while)
                block.next_s = now_s + block.period_s
            body = b"".join(pack_value(fmt, values.get(name, 0.0)) for name, fmt in block.variables)
            out.append(bytes([ident]) + stamp.to_bytes(3, "little") + body)
        return out
