"""The filvtk trame dashboard (``filvtk serve``).

Pick a bundled example, an output folder or a sweep folder of the data directory; edit the
scene in a form generated from the scene schema or as TOML; run it in the background with live
progress; play the frames in a server-rendered 3-D view (EGL/OSMesa, no display) coloured by a
field, colour map and range of your choice; plot any diagnostics column; compare two runs side
by side; open a sweep as its phase diagram; download the csv, the h5 or the whole folder; make
a movie with the same code as ``filvtk render``.

Security: only its user may drive it (:mod:`.access`): requests whose ``Host`` does not name
this server or whose ``Origin`` is another site are refused, and on a non-loopback address every
request needs the random token printed in the start URL.  It binds 127.0.0.1 unless told
otherwise; the page reads and writes only inside the data directory (:class:`.paths.DataDir`
refuses ``..``, absolute paths and links out of it, for the ``/download/`` and ``/zip/`` routes
too); scenes from the page go through :func:`filvtk.scene.load_scene`, and their errors are
shown on the page.  The page is single-user: all tabs share one state, and only the tab that
loaded last (or took over) can be used.
"""

from __future__ import annotations

import os
import sys

from ..errors import SceneError

__all__ = ["create_server", "serve"]


def create_server(data: str | os.PathLike = "out", quick: bool = False, name: str = "filvtk",
                  access=None):
    """The trame server of the dashboard, its page built: ``(server, dashboard)``.

    ``access``: the :class:`.access.Access` rules its requests must pass (default: those of
    127.0.0.1, no token).

    Raises
    ------
    SceneError
        when the data directory cannot be created.
    """
    from .. import render  # noqa: F401  (sets the off-screen EGL window before VTK renders)
    from .access import Access, middleware
    from .dashboard import Dashboard
    from .paths import DataDir
    from .routes import bind_routes

    os.environ.setdefault("TRAME_ARGS", "--server")     # trame must not parse filvtk's argv
    from trame.app import get_server

    access = access or Access.for_host("127.0.0.1")
    folder = DataDir(data)
    server = get_server(name, client_type="vue3")
    dash = Dashboard(server, folder, quick=quick)
    from .ui import build_ui, prompt_pictures

    build_ui(server, dash)
    routes = bind_routes(folder)

    def bind(wslink_server):
        wslink_server.app.middlewares.insert(0, middleware(access, lambda: server.port))
        routes(wslink_server)

    server.controller.on_server_bind.add(bind)
    server.controller.on_server_ready.add(lambda **_: prompt_pictures(server))
    server.controller.on_server_ready.add(lambda **_: dash.start_polling())
    server.controller.on_server_exited.add(lambda **_: dash.shutdown())
    return server, dash


def serve(data: str | os.PathLike = "out", host: str = "127.0.0.1", port: int = 8080,
          quick: bool = False, token: bool | None = None) -> int:
    """Run the dashboard until interrupted (what ``filvtk serve`` does); returns 0.

    ``token``: require the access token (default: when ``host`` is not a loopback address).
    The URL to open, with its token, is printed once the server listens.
    """
    from .access import Access

    access = Access.for_host(host, token)
    server, _ = create_server(data, quick=quick, access=access)

    def announce(**_):
        print(f"filvtk dashboard: {access.url(server.port)}", flush=True)
        if access.token:
            print("  (open it with its token; requests without it are refused)", flush=True)

    server.controller.on_server_ready.add(announce)
    try:
        server.start(port=port, host=host, open_browser=False, timeout=0,
                     show_connection_info=False)
    except OSError as err:                # a host that is not this machine's, or a port taken
        import errno
        import socket

        host_error = isinstance(err, socket.gaierror) or err.errno == errno.EADDRNOTAVAIL
        raise SceneError(f"cannot listen on {host}:{port} ({err.strerror or err})",
                         key="--host" if host_error else "--port",
                         value=host if host_error else port) from None
    sys.stdout.flush()
    return 0
