"""One worker thread behind a bounded queue, for nodes whose measurement takes longer than
a frame period on a slow machine: callbacks only convert and queue; the worker measures.
A full queue drops one item by policy (counted and diagnosed as dropped) instead of
growing without bound; an exception in one item is diagnosed and the worker goes on."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from agg_core.errors import UsageError
from diagnostic_msgs.msg import DiagnosticStatus

from agg_ros.diagnostics import NodeDiagnostics

__all__ = ["DROP_POLICIES", "BoundedWorker", "WorkItem"]

DROP_POLICIES = ("oldest", "newest")


@dataclass
class WorkItem:
    payload: Any
    stamp_ns: int
    inputs: int = 1             # input messages the item answers (a triplet: 3)


class BoundedWorker:
    def __init__(self, name: str, handle: Callable[[Any], None], diagnostics: NodeDiagnostics, *, depth: int,
                 policy: str, what: str = "frame", why_slow: str = "measuring is slower than the input"):
        if depth < 1:
            raise UsageError(f"parameter queue_depth={depth}: must be at least 1")
        if policy not in DROP_POLICIES:
            raise UsageError(f"parameter drop_policy={policy!r}: choose {' or '.join(DROP_POLICIES)}")
        self.handle, self.diagnostics = handle, diagnostics
        self.depth, self.policy, self.what, self.why_slow = depth, policy, what, why_slow
        self.queue: deque[WorkItem] = deque()
        self.ready = threading.Condition()
        self.stopping = False
        self.busy = False
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def submit(self, item: WorkItem) -> None:
        with self.ready:
            if len(self.queue) >= self.depth:
                dropped = self.queue.popleft() if self.policy == "oldest" else item
                if dropped is not item:
                    self.queue.append(item)
                self.diagnostics.diagnose(self.what, f"{self.what} at {dropped.stamp_ns} ns dropped: {self.why_slow} "
                                          f"(queue of {self.depth} full, drop {self.policy})", dropped=True,
                                          inputs=dropped.inputs, stamp_ns=dropped.stamp_ns)
            else:
                self.queue.append(item)
            self.ready.notify()

    @property
    def idle(self) -> bool:
        with self.ready:
            return not self.queue and not self.busy

    def _run(self) -> None:
        while True:
            with self.ready:
                while not self.queue and not self.stopping:
                    self.ready.wait()
                if self.stopping:
                    return
                item = self.queue.popleft()
                self.busy = True
            try:
                self.handle(item)
            except Exception as error:  # noqa: BLE001 - one bad item must not stop the worker
                self.diagnostics.diagnose(self.what, f"{self.what} at {item.stamp_ns} ns failed: {error!r}",
                                          level=DiagnosticStatus.ERROR, inputs=item.inputs)
            finally:
                with self.ready:
                    self.busy = False

    def stop(self, timeout_s: float = 5.0) -> None:
        with self.ready:
            self.stopping = True
            self.ready.notify_all()
        self.thread.join(timeout=timeout_s)
