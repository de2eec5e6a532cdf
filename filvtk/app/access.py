"""Who may talk to the dashboard: the ``Host`` and ``Origin`` checks and the access token.

Every HTTP request and every websocket handshake goes through :func:`middleware`:

- **Host** (DNS rebinding): the host name of the ``Host`` header must name this server.  Bound
  to a loopback address, only loopback names are accepted (``localhost``, ``127.x.y.z``,
  ``::1``); bound to another address, that address, the machine's own names and loopback names;
  bound to every interface (``0.0.0.0``, ``::``), also any IP address literal.  A rebinding
  attack needs a name of the attacker's domain: an address literal never rebinds.  The port is
  not compared (an SSH tunnel may forward another port).
- **Origin** (another site's page): a request that carries ``Origin`` (a browser sends it with
  every websocket handshake and every cross-site request) must come from this server's own
  page: its host and port equal the ``Host`` header.  ``Origin: null`` is refused; a request
  without ``Origin`` (not from a page: a script, ``curl``) is not.
- **Token**: when the server is not bound to a loopback address (or is asked to, ``--token``),
  every request must carry the random access token printed in the start URL, as Jupyter does:
  ``?token=...`` (the page URL; the answer sets an HttpOnly, SameSite=Strict cookie holding an
  HMAC of the token, so the page's own requests and its websocket need no token in their
  URLs), the cookie, or an ``Authorization: token ...`` header.

Refused requests get ``403`` and one line saying why.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import secrets
import socket
from dataclasses import dataclass, field
from urllib.parse import urlsplit

__all__ = ["Access", "is_loopback", "middleware", "host_name"]

TOKEN_PARAM = "token"
_COOKIE = "filvtk-token-{port}"
_LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost", "ip6-loopback")


def _address(name: str):
    try:
        return ipaddress.ip_address(name.strip("[]").split("%")[0])
    except ValueError:
        return None


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` serves this machine only (``127.0.0.0/8``, ``::1``,
    ``localhost``)."""
    if host.lower() in _LOOPBACK_NAMES:
        return True
    address = _address(host)
    return address is not None and address.is_loopback


def host_name(header: str) -> str:
    """The host name of a ``Host`` header (or of an origin's ``netloc``), without the port,
    lowercased: ``"127.0.0.1:8080"`` -> ``"127.0.0.1"``, ``"[::1]:80"`` -> ``"::1"``."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[1:header.find("]")] if "]" in header else header
    return header.rsplit(":", 1)[0] if header.count(":") == 1 else header


@dataclass
class Access:
    """The access rules of one dashboard server.

    Parameters
    ----------
    host : the address it binds
    token : the access token; None: none required (a loopback address); see :meth:`for_host`
    names : host names accepted in ``Host`` besides loopback names and, for a wildcard
        address, address literals
    """

    host: str
    token: str | None = None
    names: set[str] = field(default_factory=set)

    @classmethod
    def for_host(cls, host: str, token: bool | None = None) -> Access:
        """The rules for binding ``host``: a fresh random token unless the address is a
        loopback one (``token`` True or False forces it on or off)."""
        need = not is_loopback(host) if token is None else token
        names = set()
        if not is_loopback(host):
            names = {host.lower(), socket.gethostname().lower(), socket.getfqdn().lower()}
        return cls(host, secrets.token_hex(24) if need else None, names)

    @property
    def wildcard(self) -> bool:
        """Bound to every interface."""
        return self.host in ("", "0.0.0.0", "::")

    def host_allowed(self, header: str | None) -> bool:
        """Whether a ``Host`` header names this server (see the module's docstring)."""
        if not header:
            return False
        name = host_name(header)
        address = _address(name)
        if name in _LOOPBACK_NAMES or (address is not None and address.is_loopback):
            return True
        if is_loopback(self.host):
            return False
        return name in self.names or (self.wildcard and address is not None)

    @staticmethod
    def origin_allowed(origin: str | None, host: str) -> bool:
        """Whether a request with ``Origin: origin`` comes from the page of the server it
        reached as ``Host: host`` (no ``Origin``: not from a page, allowed)."""
        if origin is None:
            return True
        try:
            parts = urlsplit(origin.strip().lower())
        except ValueError:
            return False
        return parts.scheme in ("http", "https") and bool(parts.netloc) \
            and parts.netloc == host.strip().lower()

    # --- the token -----------------------------------------------------------------------------
    def _mac(self) -> str:
        return hmac.new(self.token.encode(), b"filvtk-dashboard", hashlib.sha256).hexdigest()

    def cookie_name(self, port: int) -> str:
        return _COOKIE.format(port=port)

    def token_given(self, query: str | None, authorization: str | None,
                    cookie: str | None) -> bool:
        """Whether the request shows the token: in the query, an ``Authorization: token T``
        header, or the cookie (which holds an HMAC of it)."""
        if self.token is None:
            return True

        def same(a: str | None, b: str) -> bool:
            return isinstance(a, str) and hmac.compare_digest(a.encode(), b.encode())

        scheme, _, value = (authorization or "").partition(" ")
        return same(query, self.token) or (scheme.lower() == "token" and
                                            same(value.strip(), self.token)) \
            or same(cookie, self._mac())

    def url(self, port: int) -> str:
        """The URL to open (with the token when one is needed)."""
        host = self.host
        if self.wildcard:
            host = socket.gethostname()
        elif ":" in host:
            host = f"[{host}]"
        query = f"?{TOKEN_PARAM}={self.token}" if self.token else ""
        return f"http://{host}:{port}/{query}"

    def refusal(self, headers, query: dict, cookies: dict, port: int) -> str | None:
        """Why a request with these headers, query and cookies is refused (None: allowed)."""
        host = headers.get("Host")
        if not self.host_allowed(host):
            return f"refused: Host {host!r} does not name this server (DNS rebinding?)"
        origin = headers.get("Origin")
        if not self.origin_allowed(origin, host):
            return f"refused: a page of {origin!r} may not use this dashboard"
        if not self.token_given(query.get(TOKEN_PARAM), headers.get("Authorization"),
                                cookies.get(self.cookie_name(port))):
            return ("refused: this dashboard needs its access token; open the URL printed "
                    "by 'filvtk serve' (with ?token=...)")
        return None


def middleware(access: Access, get_port):
    """The aiohttp middleware enforcing ``access`` on every request (``get_port()``: the port
    the server listens on, which names the cookie)."""
    from aiohttp import web

    def with_cookie(request, response):
        if access.token and access.token_given(request.query.get(TOKEN_PARAM), None, None):
            response.set_cookie(access.cookie_name(get_port()), access._mac(), path="/",
                                httponly=True, samesite="Strict")
        return response

    @web.middleware
    async def filvtk_access(request, handler):
        why = access.refusal(request.headers, request.query, request.cookies, get_port())
        if why is not None:
            return web.Response(status=403, text=why + "\n")
        try:
            response = await handler(request)
        except web.HTTPException as exc:          # e.g. wslink's redirect of / to index.html
            raise with_cookie(request, exc) from None
        if getattr(response, "prepared", False):   # a websocket: headers already sent
            return response
        return with_cookie(request, response)

    return filvtk_access
