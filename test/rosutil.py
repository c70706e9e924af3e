"""Helpers for tests with real ROS 2 nodes over DDS on localhost.

``start_gear_sim`` starts the node in its own process, in a namespace of its own; a
:class:`Probe` is a test node (own rclpy context) that publishes inputs, collects decoded
outputs and calls services, spinning an executor until a condition holds (never sleeping).
"""

import itertools
import os
from pathlib import Path
import selectors
import signal
import subprocess
import sys
import time

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor

from conftest import REPO
from shimmy_ros.core.formats import messages as msgs
from shimmy_ros.core.formats.cdr import MessageLibrary
from shimmy_ros.ros.gear_sim import message_class, to_qos

_counter = itertools.count()
LIBRARY = MessageLibrary()


class NodeProcess:
    """A gear_sim process; ``stop`` ends it with a signal and returns the exit status."""

    def __init__(self, args, log_path: Path, env=None, preexec_fn=None):
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env, cwd=REPO, preexec_fn=preexec_fn)

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def stop(self, sig=signal.SIGINT, timeout=20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


def node_env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO)] + [p for p in env.get('PYTHONPATH', '')
                                                       .split(os.pathsep) if p])
    return env


def start_gear_sim(tmp_path: Path, params=(), namespace=None, executable=None,
                   preexec_fn=None, params_file=None):
    """Start gear_sim with ``-p`` overrides; returns (process, namespace)."""
    ns = namespace or f'/t{os.getpid()}_{next(_counter)}'
    cmd = executable or [sys.executable, '-m', 'shimmy_ros.ros.gear_sim']
    args = list(cmd) + ['--ros-args', '-r', f'__ns:={ns}']
    if params_file is not None:
        args += ['--params-file', str(params_file)]
    args += ['-p', f'record_dir:={tmp_path / "runs"}']
    for p in params:
        args += ['-p', p]
    return NodeProcess(args, tmp_path / f'node{next(_counter)}.log', node_env(),
                       preexec_fn), ns


class Probe:
    """A test node: raw subscriptions decoded with the core codec, publishers, services."""

    def __init__(self, namespace: str):
        self.ns = namespace
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f'probe{next(_counter)}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}
        self._pubs = {}

    def topic(self, key: str) -> str:
        name = msgs.TOPICS[key].name
        if name.startswith('~/'):
            return f'{self.ns}/gear_sim/{name[2:]}'
        return name if name.startswith('/') else f'{self.ns}/{name}'

    def subscribe(self, key: str, qos=None):
        topic = msgs.TOPICS[key]
        codec = LIBRARY.codec(topic.type_name)
        store = self.received.setdefault(key, [])
        cls = message_class(topic.type_name)
        self.node.create_subscription(
            cls, self.topic(key),
            lambda data: store.append((time.monotonic(), codec.decode(data))),
            to_qos(qos or topic.qos), raw=True)
        return store

    def publisher(self, key: str, qos=None):
        topic = msgs.TOPICS[key]
        if key not in self._pubs:
            self._pubs[key] = self.node.create_publisher(message_class(topic.type_name),
                                                         self.topic(key), to_qos(qos or topic.qos))
        return self._pubs[key]

    def publish(self, key: str, message: dict, qos=None):
        topic = msgs.TOPICS[key]
        self.publisher(key, qos).publish(LIBRARY.codec(topic.type_name).encode(message))

    def publish_raw(self, key: str, data: bytes, qos=None):
        self.publisher(key, qos).publish(data)

    def publish_until(self, key: str, message: dict, predicate, what: str, timeout=20.0,
                      every=0.25) -> int:
        """Publish until ``predicate`` holds, again every ``every`` s; returns times sent.

        Best-effort inputs sent before the node's subscription accepts our publisher are
        lost (discovery is not symmetric), so an input whose effect is awaited is repeated.
        """
        sent = 0
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.publish(key, message)
            sent += 1
            resend = time.monotonic() + every
            while time.monotonic() < resend:
                self.executor.spin_once(timeout_sec=0.01)
                if predicate():
                    return sent
        raise AssertionError(f'timed out after {timeout} s waiting for {what}')

    def wait_matched(self, key: str, timeout=30.0):
        """Spin until the node subscribes to our ``key`` publisher and publishes to ours."""
        pub = self.publisher(key)
        self.spin_until(lambda: pub.get_subscription_count() > 0, timeout, f'{key} matched')

    def spin_until(self, predicate, timeout=15.0, what='condition'):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
            if predicate():
                return
        raise AssertionError(f'timed out after {timeout} s waiting for {what}')

    def spin_for(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, srv_type, name: str, request, timeout=10.0):
        client = self.node.create_client(srv_type, f'{self.ns}/gear_sim/{name}')
        self.spin_until(lambda: client.service_is_ready(), timeout, f'service {name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'response of {name}')
        return future.result()

    def diagnostics(self):
        """The latest status values of this namespace's gear_sim, or None."""
        statuses = self.statuses()
        return statuses[-1] if statuses else None

    def statuses(self):
        """Every status of this namespace's gear_sim received so far, oldest first."""
        return [status for _, message in self.received.get('diagnostics', [])
                for status in message['status']
                if status['name'].startswith(f'{self.ns}/gear_sim')]

    def wait_diagnostics(self, predicate, what, timeout=20.0):
        """Spin until the latest status satisfies ``predicate(values)``; returns the values."""
        def ok():
            status = self.diagnostics()
            return status is not None and predicate(values(status))
        self.spin_until(ok, timeout, what)
        return values(self.diagnostics())

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def set_parameter(probe, name, value):
    """Set one parameter of the probe's gear_sim through its service; the result."""
    kind = {bool: ParameterType.PARAMETER_BOOL, float: ParameterType.PARAMETER_DOUBLE,
            str: ParameterType.PARAMETER_STRING, int: ParameterType.PARAMETER_INTEGER}[type(value)]
    v = ParameterValue(type=kind)
    setattr(v, {bool: 'bool_value', float: 'double_value', str: 'string_value',
                int: 'integer_value'}[type(value)], value)
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)])
    return probe.call(SetParameters, 'set_parameters', request).results[0]


def values(status) -> dict:
    return {kv['key']: kv['value'] for kv in status['values']}


def wait_for_output(proc: subprocess.Popen, text: str, timeout: float = 60.0) -> str:
    """Read a child's stdout (a pipe) until ``text`` appears; returns what was read."""
    seen = b''
    selector = selectors.DefaultSelector()
    selector.register(proc.stdout, selectors.EVENT_READ)
    end = time.monotonic() + timeout
    while text.encode() not in seen:
        left = end - time.monotonic()
        if left <= 0 or proc.poll() is not None:
            raise AssertionError(f'no {text!r} from the process; it wrote:\n{seen.decode()}')
        if selector.select(min(left, 0.5)):
            chunk = os.read(proc.stdout.fileno(), 65536)
            seen += chunk
    selector.close()
    return seen.decode(errors='replace')


@pytest.fixture
def run(tmp_path):
    """Start gear_sim (call it with -p overrides) and a probe in its namespace; clean up."""
    started = []

    def start(*params, **kwargs):
        node, ns = start_gear_sim(tmp_path, params, **kwargs)
        probe = Probe(ns)
        started.append((node, probe))
        return node, probe

    yield start
    for node, probe in started:
        probe.close()
        node.stop(signal.SIGKILL)
