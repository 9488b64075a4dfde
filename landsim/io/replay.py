"""Opening recordings: :func:`replay` in the viewer bundled with rerun-sdk
(native, or the web viewer served on 127.0.0.1, :class:`WebViewer`), and
:func:`verify` (``rerun rrd verify``).
"""

from __future__ import annotations

import atexit
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from landsim.validate import is_int

__all__ = ["rerun_cli_path", "verify", "WebViewer", "replay"]




def rerun_cli_path() -> Path:
    """The ``rerun`` executable bundled with the installed rerun-sdk (or
    ``$RERUN_CLI_PATH``), as ``python -m rerun_cli`` finds it."""
    env = os.environ.get("RERUN_CLI_PATH")
    if env:
        path = Path(env)
    else:
        import rerun_cli

        path = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not path.is_file():
        raise RuntimeError(f"the rerun viewer executable is missing at {path}: reinstall rerun-sdk")
    return path


def _cli_env() -> dict[str, str]:
    """Environment for the rerun executable, as ``rr.spawn`` sets it (an app
    started by the SDK: no first-run analytics prompt)."""
    return dict(os.environ, RERUN_APP_ONLY="true")


#: The first four bytes of a Rerun recording (``.rrd``): RRF2 today, RRF0/RRF1 by older versions.
RRD_MAGICS = (b"RRF2", b"RRF1", b"RRF0")


def _existing_rrd(path: str | os.PathLike) -> Path:
    """``path`` if it is a file that starts like a Rerun recording (its magic bytes)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no recording at {str(path)!r}")
    try:
        with open(path, "rb") as f:
            head = f.read(4)
    except OSError as exc:
        raise ValueError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    if head not in RRD_MAGICS:
        what = "is empty" if not head else f"starts with {head!r}, not {RRD_MAGICS[0]!r}"
        raise ValueError(f"{str(path)!r} is not a Rerun recording ({what}): give a .rrd file written by "
                         "`python -m landsim run --record`")
    return path


def verify(path: str | os.PathLike) -> str:
    """Run ``rerun rrd verify`` on a recording; returns its report.

    Raises:
        ValueError: no such file, or not a Rerun recording.
        RuntimeError: the installed Rerun cannot load the recording.
    """
    path = _existing_rrd(path)
    proc = subprocess.run([str(rerun_cli_path()), "rrd", "verify", str(path)], capture_output=True, text=True,
                          timeout=300, env=_cli_env())
    report = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise RuntimeError(f"rerun rrd verify {path} failed (exit {proc.returncode}):\n{report}")
    return report


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _port(value: int | None, what: str) -> int:
    if value is None:
        return _free_port()
    if not is_int(value) or not 1 <= value <= 65535:
        raise ValueError(f"{what} must be a port number in 1..65535 or None, got {value!r}")
    return int(value)


class WebViewer:
    """The Rerun web viewer serving a recording on 127.0.0.1 (a ``rerun
    --serve-web`` process): open :attr:`url` in a browser. Stop it with
    :meth:`close` or use it as a context manager.

    Args:
        path: the ``.rrd`` file.
        port: HTTP port of the web viewer (default: a free one).
        grpc_port: port of the gRPC server the page reads the data from (default: a free one).
        timeout_s: how long to wait for the viewer to come up.

    Raises:
        ValueError: no such file, not a Rerun recording, bad port.
        RuntimeError: the viewer did not start.
    """

    def __init__(self, path: str | os.PathLike, *, port: int | None = None, grpc_port: int | None = None,
                 timeout_s: float = 30.0):
        self.path = _existing_rrd(path)
        self.port = _port(port, "port")
        self.grpc_port = _port(grpc_port, "grpc_port")
        if self.grpc_port == self.port:
            raise ValueError(f"port and grpc_port must differ, both are {self.port}")
        cmd = [
            str(rerun_cli_path()), "--serve-web", "--bind", "127.0.0.1",
            "--web-viewer-port", str(self.port), "--port", str(self.grpc_port), str(self.path),
        ]
        # its log goes to a file (a pipe nobody reads could fill up and stall it)
        self._log = tempfile.TemporaryFile(mode="w+", prefix="landsim-rerun-web-")
        self._proc: subprocess.Popen | None = None
        self.grpc_url = f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"
        #: the page to open: the web viewer, connected to the recording's server
        self.url = f"http://127.0.0.1:{self.port}/?url={self.grpc_url.replace('+', '%2B')}"
        # The server runs in its own session (a Ctrl-C in the terminal is ours
        # to handle), so nothing stops it when this process ends: close() does,
        # on every way out of the interpreter as well (an exception reaching the
        # top, sys.exit), whatever the caller's own try/finally covers.
        atexit.register(self.close)
        deadline = time.monotonic() + timeout_s
        try:
            self._proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
                                          start_new_session=True, env=_cli_env())
            while not (_listening(self.port) and _listening(self.grpc_port)):
                if self._proc.poll() is not None:
                    self._log.seek(0)
                    out = self._log.read().strip()
                    raise RuntimeError(f"the Rerun web viewer exited (status {self._proc.returncode}):\n{out}")
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the Rerun web viewer did not start within {timeout_s:g} s")
                time.sleep(0.1)
        except BaseException:  # a timeout, Ctrl-C, a signal: do not leave the server behind
            self.close()
            raise

    def wait(self) -> int:
        """Block until the viewer process ends; returns its exit status."""
        return self._proc.wait()

    def close(self) -> None:
        """Stop the viewer process (and only it); calling it again does nothing."""
        atexit.unregister(self.close)
        if self._proc is not None and self._proc.poll() is None:
            self._proc.send_signal(signal.SIGINT)
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._log.close()

    def __enter__(self) -> "WebViewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def replay(path: str | os.PathLike, *, web: bool = False, port: int | None = None, block: bool = True) -> str:
    """Open a recording in the Rerun viewer.

    Native (``web=False``): starts the viewer bundled with rerun-sdk on the
    file (it needs a display); with ``block`` waits until its window is
    closed. Web (``web=True``): serves the web viewer on 127.0.0.1 (``port``:
    its HTTP port, default a free one), prints its address and, with
    ``block``, serves until Ctrl-C.

    Returns:
        the web viewer's URL (web), or the recording's path (native).

    With ``block``, the viewer process is stopped however the wait ends
    (Ctrl-C, or any exception raised in the waiting thread, such as the
    CLI's on SIGTERM); it runs in its own session, so it would otherwise
    outlive this process.

    Raises:
        ValueError: no such file, not a Rerun recording, bad port, a port for the native viewer.
        RuntimeError: the viewer failed to start or exited with an error.
    """
    path = _existing_rrd(path)
    if not web:
        if port is not None:
            raise ValueError("port is for the web viewer (web=True)")
        cmd = [str(rerun_cli_path()), str(path)]
        if not block:
            subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True, env=_cli_env())
            return str(path)
        status = subprocess.call(cmd, env=_cli_env())
        if status != 0:
            raise RuntimeError(f"the Rerun viewer exited with status {status}")
        return str(path)
    viewer = WebViewer(path, port=port)  # closed at exit at the latest (it registers itself with atexit)
    if not block:
        print(f"Rerun web viewer for {path}: {viewer.url}", flush=True)
        return viewer.url
    # Everything after the start, the prints included, is inside the try: a
    # SIGTERM that arrives as soon as the address is printed (a supervisor that
    # read it) still stops the server before this returns.
    try:
        print(f"Rerun web viewer for {path}: {viewer.url}", flush=True)
        print("serving on 127.0.0.1 only; press Ctrl-C to stop", flush=True)
        viewer.wait()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    return viewer.url


