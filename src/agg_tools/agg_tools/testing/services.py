"""Call a ROS service from a test the way a robust client does.

`wait_for_service` returns once the server's request reader is matched; the server's response
writer may not yet have matched the client's response reader. Fast DDS then drops the answer
("failed to send response (timeout): client will not receive response"), which on a loaded
2-core CI machine happens often enough to fail a test. Every service asked through here is a
query (get_parameters, get_gradation, ...), so asking again is safe: one lost answer is retried,
and a server that never answers still fails after `timeout_s`."""

from __future__ import annotations

import time


def call_with_retry(node, executor, service_type, name: str, request, *, timeout_s: float = 60.0,
                    attempt_s: float = 5.0):
    """Ask `name` for `request` until it answers or `timeout_s` passes; None when it never does.

    `executor` must already spin `node`. The client is destroyed before returning."""
    client = node.create_client(service_type, name)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if not client.wait_for_service(timeout_sec=min(1.0, max(0.0, deadline - time.monotonic()))):
                continue
            future = client.call_async(request)
            executor.spin_until_future_complete(
                future, timeout_sec=max(0.0, min(attempt_s, deadline - time.monotonic())))
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        return None
    finally:
        node.destroy_client(client)
