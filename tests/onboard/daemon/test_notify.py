"""sd_notify (onboard/daemon/notify.py): datagrams on a real AF_UNIX socket, path and abstract namespace."""

import os
import socket

import pytest

from onboard.daemon.notify import Notifier


def receive_all(sock) -> list[str]:
    messages = []
    sock.setblocking(False)
    while True:
        try:
            messages.append(sock.recv(4096).decode())
        except BlockingIOError:
            return messages


@pytest.fixture
def path_socket(tmp_path):
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    address = str(tmp_path / "notify.sock")
    sock.bind(address)
    yield sock, address
    sock.close()


@pytest.fixture
def abstract_socket():
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    name = f"racer-test-{os.getpid()}"
    sock.bind("\0" + name)
    yield sock, "@" + name
    sock.close()


@pytest.mark.parametrize("which", ["path_socket", "abstract_socket"])
def test_messages_arrive(which, request):
    sock, address = request.getfixturevalue(which)
    notifier = Notifier.from_environment({"NOTIFY_SOCKET": address})
    assert notifier.enabled
    assert notifier.ready("waiting for B0")
    assert notifier.status("armed\npair 3")
    assert notifier.stopping()
    assert receive_all(sock) == ["READY=1\nSTATUS=waiting for B0", "STATUS=armed pair 3", "STOPPING=1"]


def test_watchdog_pings_at_half_the_interval_and_only_while_healthy(path_socket):
    sock, address = path_socket
    t = [100.0]
    env = {"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "2000000", "WATCHDOG_PID": str(os.getpid())}
    notifier = Notifier.from_environment(env, now=lambda: t[0])
    sent = []
    for step in range(12):  # 0.25 s steps over 3 s, unhealthy from 2 s on
        t[0] = 100.0 + 0.25 * step
        sent.append(notifier.watchdog(healthy=t[0] < 102.0))
    assert sent == [True, False, False, False, True, False, False, False, False, False, False, False]
    assert receive_all(sock) == ["WATCHDOG=1", "WATCHDOG=1"]


def test_watchdog_for_another_pid_is_ignored(path_socket):
    _, address = path_socket
    env = {"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "2000000", "WATCHDOG_PID": str(os.getpid() + 1)}
    assert not Notifier.from_environment(env).watchdog(healthy=True)


def test_outside_systemd_everything_is_a_no_op():
    notifier = Notifier.from_environment({})
    assert not notifier.enabled
    assert not notifier.ready() and not notifier.watchdog(True) and not notifier.stopping()


def test_a_vanished_socket_does_not_raise(tmp_path):
    notifier = Notifier(str(tmp_path / "gone.sock"))
    assert notifier.ready() is False
