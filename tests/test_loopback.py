"""The loopback guard's checks of Host, Origin and the secret (origami_lab.loopback)."""

from __future__ import annotations

import pytest

from origami_lab.loopback import (
    KEY_PARAMETER,
    LoopbackGuard,
    is_loopback_name,
    new_secret,
    request_refusal,
    secret_matches,
)

PORT = 8123


@pytest.mark.parametrize(
    ("host", "origin"),
    [
        ("127.0.0.1:8123", None),
        ("127.0.0.1:8123", "http://127.0.0.1:8123"),
        ("localhost:8123", "http://localhost:8123"),
        ("LOCALHOST:8123", "http://localhost:8123"),
        ("127.0.0.2:8123", "http://127.0.0.2:8123"),
        ("[::1]:8123", "http://[::1]:8123"),
        # Another port, or none: the browser spoke to a proxy (jupyter-server-proxy, a
        # port forward), which forwards its Host and Origin.
        ("127.0.0.1:8888", "http://127.0.0.1:8888"),
        ("hub.example.org", "https://hub.example.org"),
        ("hub.example.org:443", "https://hub.example.org"),
        ("hub.example.org:8000", "http://hub.example.org:8000"),
        ("hub.example.org", None),
    ],
)
def test_allowed(host, origin):
    assert request_refusal(host, origin, PORT) is None


@pytest.mark.parametrize(
    ("host", "origin", "why"),
    [
        (None, None, "no Host header"),
        ("", None, "no Host header"),
        ("evil.example:8123", "http://evil.example:8123", "DNS rebinding"),
        ("evil.example:8123", None, "DNS rebinding"),
        ("127.0.0.1.evil.example:8123", None, "DNS rebinding"),
        ("127.0.0.1:8123", "https://evil.example", "another site"),
        ("127.0.0.1:8123", "http://127.0.0.1:8124", "another site"),
        ("127.0.0.1:8123", "http://localhost:8123", "another site"),
        ("hub.example.org", "https://evil.example", "another site"),
        ("hub.example.org", "http://hub.example.org:8080", "another site"),
        ("hub.example.org:8000", "http://hub.example.org", "another site"),
        ("127.0.0.1:8123", "null", "not a page's http"),
        ("127.0.0.1:8123", "file://", "not a page's http"),
        ("127.0.0.1:8123", "http://127.0.0.1:99999", "not a page's http"),
        ("127.0.0.1:notaport", None, "not a host"),
        ("a b/c", None, "not a host"),
        ("user@127.0.0.1:8123", None, "not a host"),
    ],
)
def test_refused_with_the_reason(host, origin, why):
    reason = request_refusal(host, origin, PORT)
    assert reason is not None and why in reason
    if host:
        assert repr(host) in reason or repr(origin) in reason


def test_loopback_names():
    assert is_loopback_name("localhost") and is_loopback_name("127.9.9.9")
    assert is_loopback_name("::1") and is_loopback_name("localhost.")
    for name in ("localhost.evil.example", "10.0.0.1", "0.0.0.0", "example.org", ""):
        assert not is_loopback_name(name)


def test_guard_needs_the_key_only_where_asked():
    guard = LoopbackGuard(PORT)
    own = {"Host": "127.0.0.1:8123", "Origin": "http://127.0.0.1:8123"}
    assert guard.refusal(own, need_key=False) is None
    assert guard.refusal(own, guard.secret, need_key=True) is None
    assert f"no {KEY_PARAMETER}" in guard.refusal(own, need_key=True)
    assert "wrong" in guard.refusal(own, guard.secret + "x", need_key=True)
    assert "another site" in guard.refusal(
        {**own, "Origin": "https://e.org"}, guard.secret, need_key=True
    )
    assert guard.secret not in repr(guard)
    assert LoopbackGuard(PORT).secret != guard.secret


def test_secrets():
    key = new_secret()
    assert len(key) >= 43 and secret_matches(key, key)
    assert not secret_matches(key[:-1], key) and not secret_matches(None, key)
    assert not secret_matches(b"x", "x") and not secret_matches("é", "e")
