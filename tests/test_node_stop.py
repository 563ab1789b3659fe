"""A node stopped with SIGINT (as ``degwec run`` and ``ros2 launch`` stop it) first waits
until its readers have what it published: a recorder that is stopped after the nodes then
holds every message (``degwec_ros.node_main``: :class:`StopRequest`,
:func:`wait_for_acknowledgements`).

The reader here is a process of its own, stopped with SIGSTOP while the node publishes, so
that nothing it was sent can be acknowledged until it continues."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from helpers import StreamLines

N_MESSAGES = 200

_QOS = """
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                 reliability=ReliabilityPolicy.RELIABLE)
"""

#: A node run by spin_node with the default lifecycle: it publishes N messages once the flag
#: file exists and its reader is matched, then spins until stopped.
_TALKER = _QOS + """
import os, sys
from rclpy.node import Node
from std_msgs.msg import Int32
from degwec_ros.node_main import spin_node

TOPIC, FLAG, N = sys.argv[1], sys.argv[2], int(sys.argv[3])

class Talker(Node):
    def __init__(self):
        super().__init__("stop_delivery_talker")
        self.pub = self.create_publisher(Int32, TOPIC, QOS)
        self.matched = self.sent = False
        self.create_timer(0.02, self.tick)

    def tick(self):
        if not self.matched and self.pub.get_subscription_count():
            self.matched = True
            print("matched", flush=True)
        if self.matched and not self.sent and os.path.exists(FLAG):
            for i in range(N):
                self.pub.publish(Int32(data=i))
            self.sent = True
            print("published", flush=True)

sys.exit(spin_node(Talker, "talker", ["talker"]))
"""

#: A plain reader: prints "matched" once it has matched the writer, then the count of what it
#: received.
_LISTENER = _QOS + """
import sys
import rclpy
from rclpy.node import Node
from std_msgs.msg import Int32

rclpy.init()
node = Node("stop_delivery_listener")
got = []
sub = node.create_subscription(Int32, sys.argv[1], lambda msg: got.append(msg.data), QOS)
matched, count = False, 0
try:
    while rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.05)
        if not matched and sub.get_publisher_count():
            matched = True
            print("matched", flush=True)
        if len(got) != count:
            count = len(got)
            print(f"received {count} last {got[-1]}", flush=True)
except KeyboardInterrupt:
    pass
"""


def _start(script: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", script, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
                            env=dict(os.environ))


def test_a_stopped_node_waits_until_its_readers_have_what_it_sent(tmp_path: Path):
    topic = f"/stop_delivery_{os.getpid()}"
    flag = tmp_path / "go"
    listener = _start(_LISTENER, topic)
    talker = _start(_TALKER, topic, str(flag), str(N_MESSAGES))
    heard, said = StreamLines(listener, listener.stdout), StreamLines(talker, talker.stdout)
    try:
        # both ends matched; then the reader stops, and only then the node publishes
        for lines in (heard, said):
            found, seen = lines.until("matched", 60)
            assert found, seen
        listener.send_signal(signal.SIGSTOP)
        flag.write_text("")
        found, seen = said.until("published", 60)
        assert found, seen
        talker.send_signal(signal.SIGINT)
        time.sleep(1.0)
        # nothing it sent is acknowledged yet: the stopping node waits
        assert talker.poll() is None, "the node exited before its reader had its messages"
        talker.send_signal(signal.SIGINT)  # a second Ctrl-C changes nothing
        listener.send_signal(signal.SIGCONT)
        assert talker.wait(timeout=30) == 0, talker.stderr.read()
        found, seen = heard.until(f"received {N_MESSAGES} last {N_MESSAGES - 1}", 30)
        assert found, seen
    finally:
        for proc in (talker, listener):
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()


_SIGNAL_ON_THE_WAY_OUT = """
import os, signal, sys, time
from rclpy.node import Node
from degwec_ros.node_main import spin_node

class Probe(Node):
    def __init__(self):
        super().__init__("stop_way_out_probe")
        self.create_timer(0.05, lambda: os.kill(os.getpid(), signal.SIGINT))  # Ctrl-C

status = spin_node(Probe, "probe", ["probe"])
os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C, once the node has finished
time.sleep(0.2)
print("exiting with", status, flush=True)
sys.exit(status)
"""


def test_a_signal_after_the_node_has_finished_does_not_kill_the_exiting_process():
    """A second Ctrl-C can come after the node's teardown, as the process exits (the test
    of the recorder's double signal met it on a host that closed the bag in 7 ms, in 5 of 6
    runs, also while the interpreter finalized): it is ignored, and the process exits with
    its status, not killed by SIGINT (-2)."""
    proc = subprocess.run([sys.executable, "-c", _SIGNAL_ON_THE_WAY_OUT], capture_output=True,
                          text=True, timeout=60, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "exiting with 0" in proc.stdout and "KeyboardInterrupt" not in proc.stderr
