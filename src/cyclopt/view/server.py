"""Serve the view: bind a local address (a free port by default), print it, run uvicorn.

Only a loopback address is bound unless the user asks for more twice: ``--host`` names the
other address **and** ``--allow-remote`` says it is meant (the view writes files where it is
told and runs optimisations: anyone who reaches the port can). :func:`check_host` refuses
otherwise with a :class:`HostError` before any socket is opened.
"""

from __future__ import annotations

import ipaddress
import socket
from typing import Callable

__all__ = ["HostError", "check_host", "is_local", "bind", "serve", "allowed_hosts"]


class HostError(ValueError):
    """The address to bind is refused (not local without ``--allow-remote``, or not an address)."""


def is_local(host: str) -> bool:
    """Whether ``host`` is a loopback address (``127.0.0.0/8``, ``::1``) or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_host(host: str, allow_remote: bool) -> None:
    """Refuse a non-loopback ``host`` unless ``allow_remote``; refuse what is no IP address or ``localhost``."""
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise HostError(f"--host {host!r}: expected an IP address (127.0.0.1, ::1, 0.0.0.0) or localhost") from None
    if not is_local(host) and not allow_remote:
        raise HostError(f"--host {host}: not a local address; the view edits files and runs optimisations for "
                        "whoever reaches it, so it binds 127.0.0.1 only, unless --allow-remote is given too")


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: a free one, chosen by the system)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise HostError(f"cannot bind {host}:{port}: {exc.strerror}") from None
    sock.listen(64)
    sock.set_inheritable(True)
    return sock


def allowed_hosts(host: str) -> list[str]:
    """The ``Host`` header names the app accepts: the bound address, and the loopback names when it is local."""
    names = {host}
    if is_local(host) or host in ("0.0.0.0", "::"):
        names |= {"127.0.0.1", "localhost", "::1", "[::1]"}
    if host in ("0.0.0.0", "::"):  # bound everywhere (with --allow-remote): every name reaches it
        return ["*"]
    return sorted(names)


def serve(app, sock: socket.socket, *, on_ready: Callable[[], None] | None = None, log_level: str = "warning") -> None:
    """Run ``app`` on the bound ``sock`` until Ctrl-C / SIGTERM (uvicorn handles both and exits cleanly)."""
    import uvicorn

    config = uvicorn.Config(app, log_level=log_level, lifespan="off", access_log=False)
    server = uvicorn.Server(config)
    if on_ready is not None:
        original = server.startup

        async def startup(sockets=None):
            await original(sockets=sockets)
            on_ready()

        server.startup = startup  # type: ignore[method-assign]  # announce once uvicorn accepts connections
    server.run(sockets=[sock])
