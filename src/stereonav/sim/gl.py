"""One offscreen OpenGL context per process (Mesa EGL, falling back to OSMesa).

MuJoCo's Python bindings pick the GL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported;
without a display the default (GLFW) fails. This module chooses the backend itself: the user's
``MUJOCO_GL`` if set, else EGL, else OSMesa, and imports that backend's ``GLContext`` directly, so
the choice works even if ``mujoco`` was imported earlier. The context is made once and kept
current in the thread that made it; every ``World`` in the process renders through it.
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
import weakref

from stereonav.errors import RenderBackendError

_APT_HINT = "install the Mesa offscreen GL libraries: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6"
_lock = threading.Lock()
_context = None
_backend: str | None = None
_thread: int | None = None
_render_contexts: weakref.WeakSet | None = None


def _import_backend(name: str):
    if name == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        from mujoco.egl import GLContext  # noqa: PLC0415
    elif name == "osmesa":
        if os.environ.get("PYOPENGL_PLATFORM", "osmesa") != "osmesa":
            # an EGL attempt already set the platform; PyOpenGL binds it at import, so start over
            os.environ["PYOPENGL_PLATFORM"] = "osmesa"
            for mod in [m for m in sys.modules if m == "OpenGL" or m.startswith(("OpenGL.", "mujoco.egl"))]:
                del sys.modules[mod]
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        from mujoco.osmesa import GLContext  # noqa: PLC0415
    else:
        from mujoco import GLContext  # noqa: PLC0415  (glfw, glx, ...: the user asked for it)
    return GLContext


def gl_context(width: int = 1344, height: int = 752):
    """The process's GL context, created on first use and made current.

    Raises :class:`RenderBackendError` (with the apt packages to install) if neither EGL nor
    OSMesa works.
    """
    global _context, _backend, _thread
    with _lock:
        if _context is not None:
            if _thread != threading.get_ident():
                raise RenderBackendError(
                    "the GL context was created in another thread; render from the thread that made the first World"
                )
            return _context
        requested = os.environ.get("MUJOCO_GL", "").strip().lower()
        candidates = [requested] if requested else ["egl", "osmesa"]
        errors = []
        for name in candidates:
            try:
                ctx = _import_backend(name)(width, height)
                ctx.make_current()
            except Exception as exc:  # noqa: BLE001 - every failure is reported below
                errors.append(f"{name}: {type(exc).__name__}: {exc}")
                continue
            os.environ.setdefault("MUJOCO_GL", name)
            _context, _backend, _thread = ctx, name, threading.get_ident()
            atexit.register(close_gl_context)
            return ctx
        raise RenderBackendError(f"no offscreen OpenGL backend works ({'; '.join(errors)}); {_APT_HINT}")


def backend() -> str | None:
    """Name of the backend in use (``"egl"``, ``"osmesa"``, ...), None before the first context."""
    return _backend


def register_render_context(obj) -> None:
    """Remember an object with ``free()`` (a ``World``'s MjrContext holder) to free before the GL context."""
    global _render_contexts
    if _render_contexts is None:
        _render_contexts = weakref.WeakSet()
    _render_contexts.add(obj)


def close_gl_context() -> None:
    """Free the context (OSMesa prints an exception at exit otherwise)."""
    global _context, _backend
    with _lock:
        for obj in list(_render_contexts or ()):
            try:
                obj.free()
            except Exception:  # noqa: BLE001
                pass
        if _context is not None:
            try:
                _context.free()
            except Exception:  # noqa: BLE001 - at exit, nothing useful to do
                pass
            _context, _backend = None, None
