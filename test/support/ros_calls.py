"""Calling a node's services from a test, as ``ros2 service call`` / ``ros2 param set`` would."""

import time


def call_service(executor, client_node, srv_type, name, request, timeout_s: float = 10.0):
    """Wait for service ``name``, call it with ``request`` while spinning ``executor``; the response."""
    cli = client_node.create_client(srv_type, name)
    deadline = time.monotonic() + timeout_s
    while not cli.service_is_ready() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    future = cli.call_async(request)
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    assert future.done(), f"{name}: no answer in {timeout_s} s"
    return future.result()
