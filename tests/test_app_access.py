"""The dashboard lets in only its user: requests whose ``Host`` does not name the server (DNS
rebinding) or whose ``Origin`` is another site are refused, websocket handshakes included, and
with ``--token`` (always on a non-loopback address) every request needs the access token.

The rules are tested as functions, then with real clients (aiohttp's websocket client, which
sends the forged headers a browser page cannot, and Chromium) against real servers on
127.0.0.1.
"""

from __future__ import annotations

import asyncio
import re
import socket

import aiohttp
import app_browser as ab
import pytest
from conftest import need
from yarl import URL

from filvtk.app.access import Access, host_name, is_loopback


# --------------------------------------------------------------------------- the rules
@pytest.mark.parametrize("host, loopback", [
    ("127.0.0.1", True), ("127.3.4.5", True), ("::1", True), ("localhost", True),
    ("0.0.0.0", False), ("::", False), ("192.168.1.20", False), ("example.org", False)])
def test_loopback_addresses(host, loopback):
    assert is_loopback(host) is loopback
    access = Access.for_host(host)
    assert (access.token is None) is loopback                # a token off loopback only
    assert Access.for_host(host, token=True).token is not None


def test_host_names_of_headers():
    assert host_name("127.0.0.1:8080") == "127.0.0.1"
    assert host_name("[::1]:8080") == "::1"
    assert host_name("Example.ORG") == "example.org"


@pytest.mark.parametrize("bound, header, allowed", [
    ("127.0.0.1", "127.0.0.1:8080", True), ("127.0.0.1", "localhost:9999", True),
    ("127.0.0.1", "[::1]:8080", True), ("127.0.0.1", "evil.example:8080", False),
    ("127.0.0.1", "192.168.1.20:8080", False), ("127.0.0.1", "", False),
    ("192.168.1.20", "192.168.1.20:8080", True), ("192.168.1.20", "10.0.0.1:8080", False),
    ("192.168.1.20", "evil.example:8080", False), ("0.0.0.0", "10.0.0.7:8080", True),
    ("0.0.0.0", f"{socket.gethostname()}:8080", True), ("0.0.0.0", "evil.example", False)])
def test_host_header_must_name_the_server(bound, header, allowed):
    assert Access.for_host(bound).host_allowed(header) is allowed


@pytest.mark.parametrize("origin, allowed", [
    (None, True), ("http://127.0.0.1:8080", True), ("https://127.0.0.1:8080", True),
    ("http://127.0.0.1:8081", False), ("http://evil.example", False), ("null", False),
    ("file://", False), ("http://localhost:8080", False)])
def test_origin_must_be_the_page_of_the_server(origin, allowed):
    assert Access.origin_allowed(origin, "127.0.0.1:8080") is allowed


def test_the_token_in_the_url_a_header_or_the_cookie():
    access = Access.for_host("0.0.0.0")
    token = access.token
    assert re.fullmatch(r"[0-9a-f]{48}", token)
    assert access.url(8080) == f"http://{socket.gethostname()}:8080/?token={token}"
    assert access.token_given(token, None, None)
    assert access.token_given(None, f"token {token}", None)
    assert access.token_given(None, None, access._mac())
    for query, header, cookie in ((None, None, None), ("x" + token[1:], None, None),
                                  (None, f"Bearer {token}", None), (None, None, token)):
        assert not access.token_given(query, header, cookie)
    assert Access.for_host("127.0.0.1").url(8080) == "http://127.0.0.1:8080/"
    assert Access.for_host("::1", token=True).url(80).startswith("http://[::1]:80/?token=")


# --------------------------------------------------------------------------- real clients
@pytest.fixture(scope="module")
def servers(tmp_path_factory):
    """One dashboard on 127.0.0.1 as served by default, one with --token."""
    need("chromium", "egl")
    base = tmp_path_factory.mktemp("access")
    (base / "data").mkdir()
    (base / "data" / "note.txt").write_text("inside")
    with ab.serve(base / "data", base / "plain.log") as plain, \
            ab.serve(base / "data", base / "token.log", "--token") as tokened:
        yield {"plain": plain, "token": tokened, "base": base}


def attempt(url: str, headers: dict, ws: bool = False) -> int:
    """The status a request (or a websocket handshake: 101 when it opened) gets."""
    async def go():
        async with aiohttp.ClientSession() as session:
            if ws:
                try:
                    socket_ = await session.ws_connect(url, headers=headers)
                except aiohttp.WSServerHandshakeError as err:
                    return err.status
                await socket_.close()
                return 101
            async with session.get(url, headers=headers, allow_redirects=False) as r:
                await r.read()
                return r.status

    return asyncio.run(go())


def parts(url: str) -> tuple[str, int]:
    base = url.split("?")[0].rstrip("/")
    return base, int(base.rsplit(":", 1)[1])


def test_forged_origin_or_host_is_refused_and_the_real_ones_accepted(servers):
    base, port = parts(servers["plain"]["url"])
    ws = base.replace("http:", "ws:") + "/ws"
    page = base + "/index.html"
    own = f"http://127.0.0.1:{port}"
    cases = [({}, True), ({"Origin": own}, True),
             ({"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"}, True),
             ({"Origin": "http://evil.example"}, False), ({"Origin": "null"}, False),
             ({"Origin": f"http://127.0.0.1:{port + 1}"}, False),
             ({"Host": f"evil.example:{port}"}, False),
             ({"Host": f"evil.example:{port}", "Origin": f"http://evil.example:{port}"}, False)]
    for headers, ok in cases:
        assert attempt(ws, headers, ws=True) == (101 if ok else 403), headers
        assert attempt(page, headers) == (200 if ok else 403), headers
        assert attempt(base + "/download/note.txt", headers) == (200 if ok else 403), headers


def test_the_token_is_needed_and_sets_a_cookie(servers):
    url = servers["token"]["url"]
    base, port = parts(url)
    token = url.split("token=")[1]
    ws = base.replace("http:", "ws:") + "/ws"
    assert attempt(base + "/index.html", {}) == 403
    assert attempt(base + "/index.html?token=" + "0" * 48, {}) == 403
    assert attempt(base + "/download/note.txt", {}) == 403
    assert attempt(ws, {"Origin": base}, ws=True) == 403
    assert attempt(base + "/download/note.txt", {"Authorization": f"token {token}"}) == 200
    assert attempt(ws, {"Authorization": f"token {token}"}, ws=True) == 101

    async def with_cookie():
        jar = aiohttp.CookieJar(unsafe=True)                 # keeps cookies of IP addresses
        async with aiohttp.ClientSession(cookie_jar=jar) as session:
            async with session.get(f"{base}/?token={token}") as r:     # -> index.html
                assert r.status == 200
            cookie = jar.filter_cookies(URL(base)).get(f"filvtk-token-{port}")
            assert cookie is not None and token not in cookie.value
            async with session.get(base + "/download/note.txt") as r:
                assert r.status == 200 and await r.text() == "inside"
            opened = await session.ws_connect(ws, headers={"Origin": base})
            await opened.close()
            try:
                await session.ws_connect(ws, headers={"Origin": "http://evil.example"})
            except aiohttp.WSServerHandshakeError as err:
                return err.status
            return 101

    assert asyncio.run(with_cookie()) == 403


def test_the_browser_opens_the_token_url_and_nothing_else(servers):
    url = servers["token"]["url"]
    base, _ = parts(url)
    with ab.browser() as chromium:
        context = chromium.new_context(viewport=ab.VIEWPORT)
        page = ab.open_page(context, url)
        page.wait_for_selector("#view img")                  # the websocket works
        names = page.locator("#sources .v-list-item-title").all_inner_texts()
        assert "plectoneme" in names
        assert page.console.errors == []
        again = ab.open_page(context, base + "/")             # the cookie: no token needed
        again.wait_for_selector("#view img")
        assert again.console.errors == []
        ab.shot(again, "token_page", servers["base"])
        stranger = chromium.new_page()                       # no token, no cookie
        answer = stranger.goto(base + "/")
        assert answer.status == 403 and "access token" in stranger.inner_text("body")


OPENS = """(url) => new Promise(done => {
    const ws = new WebSocket(url);
    ws.onopen = () => { ws.close(); done("open"); };
    ws.onerror = () => done("refused");
})"""


def test_a_page_of_another_site_cannot_open_the_websocket(servers):
    """What the issue found: any site's page could drive the dashboard through its websocket.
    Chromium itself sends the page's Origin; the dashboard's own page still gets in."""
    base, port = parts(servers["plain"]["url"])
    ws = f"ws://127.0.0.1:{port}/ws"
    with ab.browser() as chromium:
        evil = chromium.new_page()
        evil.route("http://evil.test/**", lambda route: route.fulfill(
            status=200, content_type="text/html", body="<html><body>a page</body></html>"))
        evil.goto("http://evil.test/")
        assert evil.evaluate(OPENS, ws) == "refused"
        own = chromium.new_page()
        own.goto(base + "/index.html")
        assert own.evaluate(OPENS, ws) == "open"


def test_dns_rebinding_is_refused_in_the_browser(servers):
    """A name of another domain resolving to 127.0.0.1 (as a rebinding attack makes it):
    Chromium reaches the server, which refuses the page and its websocket."""
    _, port = parts(servers["plain"]["url"])
    with ab.browser("--host-resolver-rules=MAP rebind.test 127.0.0.1") as chromium:
        page = chromium.new_page()
        answer = page.goto(f"http://rebind.test:{port}/index.html")
        assert answer.status == 403 and "does not name this server" in page.inner_text("body")
        assert page.evaluate(OPENS, f"ws://rebind.test:{port}/ws") == "refused"
        ok = chromium.new_page()
        assert ok.goto(f"http://localhost:{port}/index.html").status == 200


def test_off_loopback_the_printed_url_carries_a_token(tmp_path):
    """``filvtk serve --host 0.0.0.0`` (every interface) prints its URL with a fresh token,
    and refuses requests without it."""
    need("egl")
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "note.txt").write_text("inside")
    log = tmp_path / "serve.log"
    urls = []
    for _ in range(2):
        with ab.serve(tmp_path / "data", log, "--host", "0.0.0.0") as served:
            url = served["url"]
            token = re.search(r"\\?token=([0-9a-f]{48})$", url)
            assert token, url
            urls.append(url)
            base = f"http://127.0.0.1:{served['port']}"
            assert attempt(base + "/download/note.txt", {}) == 403
            assert attempt(f"{base}/download/note.txt?token={token.group(1)}", {}) == 200
            assert attempt(base + "/index.html", {"Host": f"evil.example:{served['port']}",
                                                  "Authorization": f"token {token.group(1)}"}) \
                == 403
    assert urls[0].split("token=")[1] != urls[1].split("token=")[1]     # random each time
