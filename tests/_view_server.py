"""Shared by the view's tests: the small real task, and ``cyclopt view`` started as a subprocess."""

from __future__ import annotations

import http.client
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "bench" / "bestknown" / "left-double-curvature-70-mm.design.json"
RIGHT = ROOT / "bench" / "bestknown" / "right-double-curvature-70-mm.design.json"


def make_small_task(tmp_path_factory) -> Path:
    """A 20 s synthetic ESD recording written as the rig writes it and ingested (~1.5k samples per hand),
    made once per test session (both view test modules use it; ~20 s)."""
    from cyclopt.data.synth import default_taskspace
    from cyclopt.data.taskspace import save_taskspace

    folder = tmp_path_factory.getbasetemp() / "view-task"
    path = folder / "esd-20s.npz"
    if not path.exists():
        folder.mkdir(exist_ok=True)
        save_taskspace(default_taskspace(0, preset="esd", duration=20.0), path)  # atomic: whole or absent
    return path


class Server:
    """``cyclopt view`` as a subprocess; ``port`` once it printed its address (read, not slept for)."""

    def __init__(self, *args: str):
        code = "from cyclopt.cli import main; main()"
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([sys.executable, "-c", code, "view", *args, "--no-browser"], cwd=ROOT, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stderr: list[str] = []
        threading.Thread(target=lambda: self.stderr.extend(self.proc.stderr), daemon=True).start()
        self.port = None
        for line in self.proc.stdout:  # blocks until the address line (or the process ends)
            if line.startswith("cyclopt view: http://"):
                self.url = line.split()[2]
                self.port = int(self.url.rstrip("/").rsplit(":", 1)[1])
                break
        if self.port is None:
            self.proc.wait(timeout=60)
            raise RuntimeError(f"cyclopt view did not start: {''.join(self.stderr)}")

    def request(self, method: str, path: str, body=None, headers=None):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=600)
        hdrs = dict(headers or {})
        data = None
        if body is not None:
            data = json.dumps(body) if not isinstance(body, (bytes, str)) else body
            hdrs.setdefault("Content-Type", "application/json")
        conn.request(method, path, body=data, headers=hdrs)
        r = conn.getresponse()
        out = r.status, r.read()
        conn.close()
        return out

    def raw(self, request_line: bytes) -> bytes:
        import socket

        with socket.create_connection(("127.0.0.1", self.port), timeout=60) as s:
            s.sendall(request_line + b"\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
            chunks = []
            while True:
                c = s.recv(65536)
                if not c:
                    break
                chunks.append(c)
        return b"".join(chunks)

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()
