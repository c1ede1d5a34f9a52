"""Guard a loopback web server that a page in the student's own browser talks to.

A server bound to 127.0.0.1 is not private from the browser: any web page the student
visits can send requests to ``http://127.0.0.1:PORT/`` and open ``ws://127.0.0.1:PORT/ws``
(websockets are not held by the same-origin policy). The viewer's server (and any such
bridge, e.g. one for Web Serial) therefore checks three things, in the order a request
meets them:

1. **Host**, against DNS rebinding. A browser that reaches our socket directly names our
   port in ``Host``, and the name must then be a loopback one (``localhost``,
   ``127.x.y.z``, ``[::1]``). A page on ``evil.example`` whose DNS answer was switched to
   127.0.0.1 sends ``Host: evil.example:PORT``: it is refused, so it never reads our page
   although the browser counts it as same-origin. A ``Host`` naming another port, or none,
   reached us through something the browser spoke to instead: jupyter-server-proxy
   (``/user/NAME/proxy/PORT/``), which copies the browser's own ``Host`` and ``Origin``
   unchanged (``proxy_request_headers`` copies the request's headers, checked on
   jupyter-server-proxy 4.6) after the Jupyter server has authenticated the browser and
   checked its Origin; or an SSH / VS Code port forward.
2. **Origin**, against cross-site pages. A browser's websocket always carries the origin
   of the page that opened it. It must be the origin the browser reached us by, i.e.
   equal to ``Host`` (ports compared with the scheme's default filled in), the rule of
   tornado's and Jupyter's default ``check_origin``; ``null`` (sandboxed frames,
   ``file://``) is refused. No ``Origin`` at all is not a browser page (a script, a test)
   and passes on to the secret.
3. **A secret**, the check that rests on no header heuristics. Each server draws a random
   key (:func:`new_secret`) and embeds it in the page it hands out; the page presents it
   when it opens the websocket (query parameter :data:`KEY_PARAMETER`, which
   jupyter-server-proxy forwards with the rest of the query). A cross-origin page cannot
   read our page (same-origin policy), and check 1 closes the one way of becoming
   same-origin, so only our own page knows the key.

Not covered: another user or process on the same machine can fetch the page like any
HTTP client (every user of one machine shares its loopback; hub spawners that give each
student a container, such as DockerSpawner or KubeSpawner, do not share it).

Use, with tornado: keep one :class:`LoopbackGuard` per server, call
:func:`refuse_unless_allowed` from the ``prepare`` of every handler (``need_key=True`` for
the websocket), let ``check_origin`` return True (the guard did it, and also sees a
missing Origin), and put :meth:`LoopbackGuard.secret` into the page the server serves.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from urllib.parse import urlsplit

import tornado.web

#: The websocket URL's query parameter that carries the server's secret.
KEY_PARAMETER = "origami_key"

_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def new_secret() -> str:
    """A fresh random key: 32 bytes from :mod:`secrets`, URL-safe text (43 characters)."""
    return secrets.token_urlsafe(32)


def is_loopback_name(hostname: str) -> bool:
    """Whether a host name (no port, no brackets) always means this machine.

    ``localhost`` and loopback literals (127.0.0.0/8, ::1); never a DNS name another
    party could point at 127.0.0.1.
    """
    name = hostname.lower().rstrip(".")
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def _split_host(host: str) -> tuple[str, int | None]:
    """``Host`` header → (hostname, port or None); ValueError when it is not one."""
    parts = urlsplit("//" + host)
    if not parts.hostname or parts.path or parts.query or parts.username is not None:
        raise ValueError(host)
    return parts.hostname, parts.port  # .port raises ValueError on a bad port


def request_refusal(host: str | None, origin: str | None, port: int) -> str | None:
    """Why a request to the loopback server on ``port`` must be refused, or None.

    Parameters
    ----------
    host : str or None
        The request's ``Host`` header (None when absent).
    origin : str or None
        Its ``Origin`` header (None when absent: not a browser page).
    port : int
        The TCP port the server is bound to.

    Returns
    -------
    str or None
        A sentence naming the header, its value and what was expected; None if the
        request may go on (to the secret's check, for a websocket).
    """
    if not host:
        return f"the request has no Host header; expected e.g. 127.0.0.1:{port}"
    try:
        hostname, host_port = _split_host(host)
    except ValueError:
        return f"Host {host!r} is not a host[:port]"
    direct = (80 if host_port is None else host_port) == port
    if direct and not is_loopback_name(hostname):
        return (
            f"Host {host!r} names this server's port {port} but not a loopback name "
            "(localhost, 127.0.0.1, [::1]): refused as DNS rebinding"
        )
    if origin is None:
        return None
    try:
        o = urlsplit(origin)
        o_port = o.port if o.port is not None else _DEFAULT_PORTS.get(o.scheme)
    except ValueError:
        o, o_port = None, None
    if o is None or o.scheme not in ("http", "https") or not o.hostname or o_port is None:
        return f"Origin {origin!r} is not a page's http(s) origin"
    same_port = o_port == host_port if host_port is not None else o_port == _DEFAULT_PORTS[o.scheme]
    if o.hostname != hostname or not same_port:
        return (
            f"Origin {origin!r} is not the origin this server was reached by (Host {host!r}): "
            "a page of another site"
        )
    return None


def secret_matches(given, secret: str) -> bool:
    """Whether ``given`` is the secret, compared in constant time; False for a non-str."""
    if not isinstance(given, str):
        return False
    return hmac.compare_digest(given.encode("utf-8"), secret.encode("utf-8"))


@dataclass(frozen=True)
class LoopbackGuard:
    """The checks of this module for one server: its port and its secret.

    Parameters
    ----------
    port : int
        The TCP port the server is bound to (on loopback).
    secret : str
        The key its page presents; a fresh :func:`new_secret` by default. Kept out of
        the repr.
    """

    port: int
    secret: str = field(default_factory=new_secret, repr=False)

    def refusal(
        self, headers: Mapping[str, str], key: str | None = None, *, need_key: bool
    ) -> str | None:
        """Why a request with these headers (and ``key``) must be refused, or None.

        ``need_key`` is True for the websocket (the secret must be presented) and False
        for the page and its assets (Host and Origin only).
        """
        reason = request_refusal(headers.get("Host"), headers.get("Origin"), self.port)
        if reason is None and need_key:
            if key is None:
                reason = f"no {KEY_PARAMETER} given: only the page this server served knows it"
            elif not secret_matches(key, self.secret):
                reason = f"wrong {KEY_PARAMETER}: not the key of the page this server served"
        return reason


def refuse_unless_allowed(handler, guard: LoopbackGuard, *, need_key: bool) -> bool:
    """For a tornado handler's ``prepare``: answer 403 with the reason, or let it go on.

    The refusal is answered (status 403, the reason as plain text) rather than raised, so
    that tornado logs nothing: a probing page would otherwise write warnings, with the
    URL, into the notebook. When ``prepare`` has answered, tornado calls no ``get`` (and
    a ``WebSocketHandler`` does not upgrade).

    Parameters
    ----------
    handler : tornado.web.RequestHandler
        The handler (a ``WebSocketHandler`` too: ``prepare`` runs before the upgrade).
    guard : LoopbackGuard
        The server's guard.
    need_key : bool
        Whether the request must carry the secret in :data:`KEY_PARAMETER`.

    Returns
    -------
    bool
        True if the request may go on, False if it was refused.
    """
    key = handler.get_query_argument(KEY_PARAMETER, None)
    reason = guard.refusal(handler.request.headers, key, need_key=need_key)
    if reason is None:
        return True
    handler.set_status(403)
    handler.set_header("Content-Type", "text/plain; charset=utf-8")
    handler.finish(reason + "\n")
    return False


class NoContent(tornado.web.RequestHandler):
    """``/favicon.ico`` and the like: 204, so a browser asks once and logs no 404."""

    def get(self) -> None:
        self.set_status(204)
