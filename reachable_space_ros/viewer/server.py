"""The Foxglove WebSocket server of the live view (foxglove-sdk, subprotocol foxglove.sdk.v1).

``start_server(host, port, listener, asset_roots)``:

- listens on 127.0.0.1 by default; any other host is a warning (the view has no
  authentication: everything the robot publishes is readable by whoever can connect);
- advertises no capability that lets a client publish, call services or set parameters
  (``capabilities=[]``); the only thing a client may ask for is a mesh of the URDF
  (``package://`` and ``file://`` URIs under ``asset_roots``, mesh and texture files only);
- a port in use (foxglove_bridge's default is 8765 too) is a ``ViewerError`` naming ``--port``.
"""
from __future__ import annotations

import errno
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from reachable_space_ros.core.errors import ReachableSpaceError

DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
LOOPBACK_HOSTS = {"127.0.0.1", "localhost", "::1"}
SERVER_NAME = "reachable_space"
ASSET_SUFFIXES = {".dae", ".stl", ".obj", ".glb", ".gltf", ".png", ".jpg", ".jpeg"}


class ViewerError(ReachableSpaceError, RuntimeError):
    """The live view cannot start (port in use, bad host, foxglove-sdk missing)."""


def _port_free(host: str, port: int) -> bool:
    """Whether ``host:port`` can be bound now (checked before the SDK tries: a clear error)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return False
            raise ViewerError(f"cannot listen on {host}:{port}: {exc.strerror}") from exc
    return True


def asset_path(uri: str, roots: Sequence[Path]) -> Path | None:
    """The file a ``package://pkg/path`` or ``file://`` URI of the URDF names, if it is a mesh
    or texture under one of ``roots`` (``package://pkg/x`` is looked up as ``root/pkg/x``)."""
    parsed = urlparse(uri)
    if parsed.scheme == "package":
        rel = Path(parsed.netloc) / unquote(parsed.path).lstrip("/")
        candidates = [Path(root) / rel for root in roots]
    elif parsed.scheme == "file":
        candidates = [Path(unquote(parsed.path))]
    else:
        return None
    for path in candidates:
        try:
            path = path.resolve(strict=True)
        except OSError:
            continue
        inside = any(path.is_relative_to(Path(root).resolve()) for root in roots)
        if inside and path.is_file() and path.suffix.lower() in ASSET_SUFFIXES:
            return path
    return None


def start_server(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, listener: Any = None,
                 asset_roots: Sequence[Path] = (), warn=sys.stderr) -> Any:
    """The running ``foxglove.WebSocketServer`` (module docstring); ``.stop()`` ends it."""
    try:
        import foxglove
    except ImportError as exc:  # pragma: no cover - a broken install
        raise ViewerError("the live view needs foxglove-sdk (pip install foxglove-sdk)") from exc
    if not 0 <= port <= 65535:
        raise ViewerError(f"--port must be in 0..65535, got {port}")
    if port and not _port_free(host, port):
        raise ViewerError(f"port {port} on {host} is in use (foxglove_bridge also uses "
                          f"{DEFAULT_PORT}); choose another with --port")
    if host not in LOOPBACK_HOSTS and warn is not None:
        print(f"warning: the live view listens on {host}:{port}, reachable from other machines "
              "without authentication; use --host 127.0.0.1 to keep it local", file=warn,
              flush=True)
    roots = [Path(r) for r in asset_roots]

    def fetch_asset(uri: str) -> bytes | None:
        path = asset_path(uri, roots)
        return path.read_bytes() if path is not None else None

    try:
        return foxglove.start_server(name=SERVER_NAME, host=host, port=port, capabilities=[],
                                     server_listener=listener,
                                     asset_handler=fetch_asset if roots else None)
    except Exception as exc:  # the SDK raises RuntimeError with the OS reason
        raise ViewerError(f"cannot start the Foxglove server on {host}:{port}: {exc}; "
                          "choose another with --port") from exc
