"""Child processes of the node benches: stopping a node as a user does."""

import signal
import subprocess


def stop(proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    """SIGINT (Ctrl-C) to ``proc``, then wait ``timeout_s`` for it; killed when it is not done."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
