"""The filvtk trame dashboard (``filvtk serve``).

Pick a bundled example or an output folder of the data directory, run a scene in the
background with live progress, play the frames in a server-rendered 3-D view (EGL/OSMesa, no
display), colour by a field, plot the diagnostics, and make a movie with the same code as
``filvtk render``, offered for download.

Security: it binds 127.0.0.1 unless told otherwise; the page can read and write only inside the
data directory (:class:`.paths.DataDir` refuses ``..``, absolute paths and links out of it,
including for the ``/download/`` route); scenes from the page go through
:func:`filvtk.scene.load_scene`, and their errors are shown on the page.
"""

from __future__ import annotations

import os

from ..errors import SceneError

__all__ = ["create_server", "serve"]


def _download_route(data):
    """``GET /download/<path>``: a file of the data directory as an attachment; 403 outside."""
    from aiohttp import web

    async def download(request):
        try:
            path = data.resolve(request.match_info["path"], must_exist=True)
        except SceneError as err:
            return web.Response(status=403, text=f"{err}\n")
        if not path.is_file():
            return web.Response(status=404, text="not a file\n")
        return web.FileResponse(path, headers={
            "Content-Disposition": f'attachment; filename="{path.name}"'})

    def bind(wslink_server):
        wslink_server.app.router.add_get("/download/{path:.*}", download)

    return bind


def create_server(data: str | os.PathLike = "out", quick: bool = False, name: str = "filvtk"):
    """The trame server of the dashboard, its page built: ``(server, dashboard)``.

    Raises
    ------
    SceneError
        when the data directory cannot be created.
    """
    from .. import render  # noqa: F401  (sets the off-screen EGL window before VTK renders)
    from .dashboard import Dashboard
    from .paths import DataDir

    os.environ.setdefault("TRAME_ARGS", "--server")     # trame must not parse filvtk's argv
    from trame.app import get_server

    folder = DataDir(data)
    server = get_server(name, client_type="vue3")
    dash = Dashboard(server, folder, quick=quick)
    from .ui import build_ui

    build_ui(server, dash)
    server.controller.on_server_bind.add(_download_route(folder))
    server.controller.on_server_ready.add(lambda **_: _start_polling(dash))
    server.controller.on_server_exited.add(lambda **_: dash.shutdown())
    return server, dash


def _start_polling(dash) -> None:
    import asyncio

    dash._poll_task = asyncio.ensure_future(dash.poll())


def serve(data: str | os.PathLike = "out", host: str = "127.0.0.1", port: int = 8080,
          quick: bool = False) -> int:
    """Run the dashboard until interrupted (what ``filvtk serve`` does); returns 0."""
    server, _ = create_server(data, quick=quick)
    try:
        server.start(port=port, host=host, open_browser=False, timeout=0,
                     show_connection_info=True)
    except OSError as err:
        raise SceneError(f"cannot listen on {host}:{port} ({err.strerror or err})",
                         key="--port", value=port) from None
    return 0
