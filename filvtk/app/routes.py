"""The dashboard's HTTP routes besides the page and its websocket.

- ``GET /download/<path>``: a file of the data directory as an attachment (403 outside it);
- ``GET /zip/<path>``: a folder of the data directory as ``<name>.zip`` (hidden files, such as
  the run lock, and links leading out of the data directory left out);
- ``POST /paraview/``: the answer trame's page expects from a session launcher.  The page
  first asks ``<page>/paraview/`` where its websocket is and only falls back to ``/ws`` when
  that fails, which left ``HTTP 405`` in the console on every load; the answer names the
  server's own websocket (``USE_HOST`` is replaced by the page with the address it used).

Every route runs behind :func:`filvtk.app.access.middleware`.
"""

from __future__ import annotations

import asyncio
import os
import tempfile
import zipfile
from pathlib import Path

from ..errors import SceneError
from .paths import DataDir

__all__ = ["bind_routes", "zip_folder", "LAUNCHER"]

LAUNCHER = "paraview/"
_CHUNK = 1 << 16


def zip_folder(data: DataDir, folder: Path, out) -> int:
    """Write the files under ``folder`` (inside ``data``) into the zip file ``out`` with paths
    ``<folder name>/...``; hidden files and folders and links out of ``data`` are left out.
    Returns the number of files written."""
    count = 0
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for root, dirs, files in os.walk(folder):
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            for name in sorted(files):
                path = Path(root) / name
                if name.startswith(".") or not path.is_file() or not data.contains(path):
                    continue
                archive.write(path, Path(folder.name) / path.relative_to(folder))
                count += 1
    return count


def bind_routes(data: DataDir):
    """The ``on_server_bind`` callback adding the routes to wslink's aiohttp application."""
    from aiohttp import web

    def resolve(request, kind: str):
        try:
            path = data.resolve(request.match_info["path"], must_exist=True)
        except SceneError as err:
            return None, web.Response(status=403, text=f"{err}\n")
        if (kind == "file" and not path.is_file()) or (kind == "dir" and not path.is_dir()):
            return None, web.Response(status=404, text=f"not a {kind}\n")
        return path, None

    async def download(request):
        path, refusal = resolve(request, "file")
        if refusal is not None:
            return refusal
        return web.FileResponse(path, headers={
            "Content-Disposition": f'attachment; filename="{path.name}"'})

    async def zipped(request):
        folder, refusal = resolve(request, "dir")
        if refusal is not None:
            return refusal
        handle, temp = tempfile.mkstemp(suffix=".zip", prefix="filvtk-")
        os.close(handle)
        try:
            await asyncio.to_thread(zip_folder, data, folder, temp)
            response = web.StreamResponse(headers={
                "Content-Type": "application/zip",
                "Content-Disposition": f'attachment; filename="{folder.name}.zip"',
                "Content-Length": str(os.path.getsize(temp))})
            await response.prepare(request)
            with open(temp, "rb") as stream:
                while chunk := stream.read(_CHUNK):
                    await response.write(chunk)
            await response.write_eof()
            return response
        finally:
            os.unlink(temp)

    async def launcher(request):
        base = request.path[: -len(LAUNCHER)] if request.path.endswith(LAUNCHER) else "/"
        scheme = "wss" if request.secure else "ws"
        return web.json_response({"sessionURL": f"{scheme}://USE_HOST{base}ws"})

    def bind(wslink_server):
        router = wslink_server.app.router
        router.add_get("/download/{path:.*}", download)
        router.add_get("/zip/{path:.*}", zipped)
        router.add_post(f"/{LAUNCHER}", launcher)

    return bind
