"""Fair shares of the ground-station socket: the datagrams read are queued per sender and
served round-robin, at most ``PER_SENDER`` of one sender and ``PER_READ`` in all per loop. A
burst from the real ground station waits in its queue for the next loops; a flood fills only
its own sender's queue (``BACKLOG_PER_SENDER``) and the shared bound (``BACKLOG_BYTES``), past
which it is dropped unparsed and counted. Memory stays bounded whatever arrives."""
from __future__ import annotations

from collections import deque

PER_SENDER = 32                # datagrams parsed per sender per loop
PER_READ = 256                 # datagrams parsed per loop in all (~1 ms)
BACKLOG_PER_SENDER = 512       # datagrams waiting per sender
BACKLOG_BYTES = 1 << 20        # bytes waiting in all


class Inbox:
    def __init__(self):
        self.queues: dict = {}            # sender -> deque of datagrams, in serving order
        self.bytes = 0
        self.dropped = 0

    def put(self, addr, data: bytes) -> None:
        queue = self.queues.setdefault(addr, deque())
        if len(queue) >= BACKLOG_PER_SENDER or self.bytes + len(data) > BACKLOG_BYTES:
            self.dropped += 1
            if not queue:
                del self.queues[addr]
            return
        queue.append(data)
        self.bytes += len(data)

    def take(self) -> list:
        """This loop's share: (sender, datagram) pairs, round-robin over the senders."""
        out: list = []
        for addr in list(self.queues):
            if len(out) >= PER_READ:
                break
            queue = self.queues.pop(addr)
            for _ in range(min(PER_SENDER, len(queue), PER_READ - len(out))):
                data = queue.popleft()
                self.bytes -= len(data)
                out.append((addr, data))
            if queue:
                self.queues[addr] = queue          # to the back of the line
        return out

    def __len__(self) -> int:
        return sum(len(q) for q in self.queues.values())

    def __bool__(self) -> bool:
        return bool(self.queues)         # a queue is dropped when it empties
