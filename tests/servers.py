"""A real grfsim server on a loopback port, for the service and dashboard tests."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir, workers=2, token=None, **env):
        self.port = free_port()
        self.data_dir = Path(data_dir)
        self.url = f"http://127.0.0.1:{self.port}"
        e = {**os.environ, "GRFSIM_DATA_DIR": str(data_dir), "GRFSIM_WORKERS": str(workers),
             **{k: str(v) for k, v in env.items()}}
        e.pop("GRFSIM_API_TOKEN", None)
        if token:
            e["GRFSIM_API_TOKEN"] = token
        self.proc = subprocess.Popen([sys.executable, "-m", "grfsim.cli", "serve", "--port", str(self.port)],
                                     env=e, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                urllib.request.urlopen(self.url + "/healthz", timeout=1).read()
                return
            except OSError:
                if self.proc.poll() is not None:
                    raise RuntimeError(self.proc.stderr.read().decode())
                time.sleep(0.2)
        raise RuntimeError("server did not start")

    def stop(self):
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
