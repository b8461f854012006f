"""The browser viewer: a viser server drawing the map as splats, the trajectories, the cameras, the current
frame beside its render, the run's numbers, and toggles for the colouring (colour, depth, classes, VCVP
outliers) and for jumping to a keyframe.

viser is an optional extra; `open_viewer` says how to install it when it is missing.
"""

from __future__ import annotations

import errno
import socket
import threading
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from neds_slam.common.errors import UserError
from neds_slam.viewer.scene import UP_VECTORS, CameraPose, SplatArrays, side_by_side

#: The colourings of the splats the page offers (those a map can't give are left out).
COLORINGS = ("color", "depth", "classes", "VCVP outliers")
LOCALHOST = "127.0.0.1"


class ViewerUnavailable(UserError):
    """The viewer was asked for but viser is not installed."""


class ViewerAddressError(UserError):
    """The viewer cannot listen where it was asked to: a host that is not this machine's, or no free port."""


#: How many ports after a busy one the viewer tries (viser itself tried 1000, and hung when none would do).
PORT_TRIES = 100


def check_listen_address(host: str, option: str = "--host") -> None:
    """Check that the viewer can listen on `host` here (resolved, and each of its addresses bound on a free
    port), before anything else is done.

    viser retries the next port on any failure to bind and waits for one that succeeds: with an address
    that is not on this machine (203.0.113.7) none does, and `view --host` or `run --viewer-host` hung
    without a word.

    Raises:
        ViewerAddressError: naming `option` and `host`, with the system's reason.
    """
    if not host.strip():  # an unset variable: it listened on every interface and printed http://:PORT
        raise ViewerAddressError(f"{option}: empty (an unset variable?); give an address of this machine, "
                                 "127.0.0.1 for this machine only or 0.0.0.0 for every interface")
    problem = _bind_problem(_addresses(host, option), 0)
    if problem is not None:
        raise _address_error(host, option, problem)


def listening_port(host: str, port: int, *, host_option: str = "--host", port_option: str = "--port") -> int:
    """The port the viewer will listen on: `port` when it is free on `host` (0: any free one), else the next
    free one, said in one line (`viewer: port 8080 is in use on 127.0.0.1; using 8081 instead`).

    Raises:
        ViewerAddressError: `host` is not this machine's (see `check_listen_address`), or `port` and the
            PORT_TRIES after it are all in use.
    """
    addresses = _addresses(host, host_option)
    last = min(port + PORT_TRIES, 65535) if port else 0
    for candidate in range(port, last + 1):
        problem = _bind_problem(addresses, candidate)
        if problem is None:
            if candidate != port:
                print(f"viewer: port {port} is in use on {host or 'every interface'}; using {candidate} instead "
                      f"(give {port_option} to choose another)")
            return candidate
        if problem.errno != errno.EADDRINUSE:
            raise _address_error(host, host_option, problem)
    raise ViewerAddressError(f"{port_option} {port}: ports {port} to {last} are all in use on {host}; give another "
                             f"{port_option} (0 picks any free one)")


def viewer_url(host: str, port: int) -> str:
    """The page's address: localhost for 127.0.0.1, an IPv6 address in brackets (http://[::1]:8080)."""
    shown = "localhost" if host == LOCALHOST else host
    if ":" in shown:
        shown = f"[{shown}]"
    return f"http://{shown}:{port}"


def _addresses(host: str, option: str) -> list[tuple]:
    """(family, sockaddr) of every address asyncio (under viser) would listen on for `host`."""
    try:
        found = socket.getaddrinfo(host or None, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise ViewerAddressError(f"{option} {host}: not an address or host name this machine can resolve ({reason}); "
                                 "give one of its addresses (127.0.0.1, 0.0.0.0 for every interface)") from None
    unique = []
    for family, _, _, _, sockaddr in found:
        if (family, sockaddr[:2]) not in [(f, a[:2]) for f, a in unique]:
            unique.append((family, sockaddr))
    return unique


def _bind_problem(addresses: list[tuple], port: int) -> OSError | None:
    """Bind a listening socket on each address at `port` as asyncio would (SO_REUSEADDR, IPv6-only for
    IPv6), then release them; the first OSError, or None when every bind succeeded."""
    sockets = []
    try:
        for family, sockaddr in addresses:
            sock = socket.socket(family, socket.SOCK_STREAM)
            sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6 and hasattr(socket, "IPV6_V6ONLY"):
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            sock.bind((sockaddr[0], port, *sockaddr[2:]))
        return None
    except OSError as error:
        return error
    finally:
        for sock in sockets:
            sock.close()


def _address_error(host: str, option: str, error: OSError) -> ViewerAddressError:
    reason = error.strerror or str(error)
    if error.errno == errno.EADDRNOTAVAIL:
        reason = f"not an address of this machine: {reason}"
    return ViewerAddressError(f"{option} {host}: the viewer cannot listen there ({reason}); give one of this "
                              "machine's addresses (127.0.0.1, the default, or 0.0.0.0 for every interface)")


def import_viser():
    """The viser module, or a ViewerUnavailable saying how to get it."""
    try:
        import viser
    except ImportError as error:
        raise ViewerUnavailable(f"--viewer: needs viser ({error}); install it with pip install -e \".[viewer]\" "
                                "or pip install viser") from None
    return viser


def check_host(host: str) -> None:
    """Warn when the viewer is exposed beyond this machine (anyone who can reach the port sees the map)."""
    if host not in (LOCALHOST, "localhost", "::1"):
        warnings.warn(f"the viewer listens on {host}: anyone who can reach this port sees the map and the "
                      "frames; the default, 127.0.0.1, with an SSH tunnel (ssh -L PORT:localhost:PORT) is safer",
                      stacklevel=3)


@dataclass
class MapViewer:
    """One viser server and the scene it shows. All methods are cheap to call with no page open.

    Args:
        port: TCP port (0 picks a free one; see `port` after construction).
        host: interface to listen on; localhost by default.
        title: shown in the page's panel.
    """

    port: int = 8080
    host: str = LOCALHOST
    title: str = "neds_slam"
    #: The command-line options of host and port, for the messages (`run` names them --viewer-host and --viewer).
    host_option: str = "--host"
    port_option: str = "--port"
    _server: object = field(init=False, repr=False)
    # Re-entrant: viser runs the dropdown's callback (a redraw) synchronously when its options change.
    _lock: threading.RLock = field(init=False, repr=False, default_factory=threading.RLock)
    _colorings: dict[str, np.ndarray] = field(init=False, default_factory=dict)
    _splats: Callable[[np.ndarray | None], SplatArrays] | None = field(init=False, default=None)
    _keyframes: list[CameraPose] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        viser = import_viser()
        check_host(self.host)
        # Checked first: viser waits forever for a port it can bind, and moves to another without a word.
        port = listening_port(self.host, self.port, host_option=self.host_option, port_option=self.port_option)
        self._server = viser.ViserServer(host=self.host, port=port, label=self.title, verbose=False)
        self.port = int(self._server.get_port())
        if port and self.port != port:  # taken in between: viser moved on by itself
            print(f"viewer: port {port} is in use on {self.host}; using {self.port} instead")
        gui = self._server.gui
        self._stats = gui.add_markdown(f"**{self.title}**")
        self._coloring = gui.add_dropdown("Colour by", options=("color",), initial_value="color")
        self._coloring.on_update(lambda _: self._redraw_splats())
        self._legend = gui.add_markdown("")
        self._keyframe = gui.add_slider("Keyframe", min=0, max=1, step=1, initial_value=0, disabled=True)
        self._jump = gui.add_button("Jump to keyframe", disabled=True)
        self._jump.on_click(lambda event: self._jump_to_keyframe(event.client))
        self._images = None

    # ------------------------------------------------------------------------------------ state
    @property
    def url(self) -> str:
        return viewer_url(self.host, self.port)

    def has_clients(self) -> bool:
        """Whether a page is open (a closed page makes every update a no-op for the caller to skip)."""
        return len(self._server.get_clients()) > 0

    def stop(self) -> None:
        self._server.stop()

    # ------------------------------------------------------------------------------------ content
    def set_splats(self, make: Callable[[np.ndarray | None], SplatArrays],
                   colorings: dict[str, np.ndarray | Callable[[], np.ndarray]]) -> None:
        """Show the map. `make(rgbs)` returns the splat arrays drawn with colours `rgbs` [N, 3] (None: the
        map's own); `colorings` maps a name of COLORINGS to its [N, 3] colours, or to a function giving
        them when first chosen (the options offered)."""
        with self._lock:
            self._splats = make
            self._colorings = dict(colorings)
            options = ("color", *[name for name in COLORINGS[1:] if name in self._colorings])
            if tuple(self._coloring.options) != options:
                self._coloring.options = options
            self._redraw_splats()

    def _redraw_splats(self) -> None:
        # Under the lock to the end: a redraw from the page's dropdown must not send an older map after a
        # newer one. A colouring given as a function is computed on first use (VCVP's check is costly).
        with self._lock:
            if self._splats is None:
                return
            name = self._coloring.value
            colors = self._colorings.get(name) if name != "color" else None
            if callable(colors):
                colors = self._colorings[name] = colors()
            arrays = self._splats(colors)
            self._server.scene.add_gaussian_splats("/map", arrays.centers, arrays.covariances, arrays.rgbs,
                                                   arrays.opacities)

    def set_view(self, world_up: str, position: np.ndarray, look_at: np.ndarray) -> None:
        """Which world axis is up ('+z', '-y', ...) and where a newly opened page's camera starts."""
        self._server.scene.set_up_direction(world_up)
        camera = self._server.initial_camera
        camera.position = tuple(float(v) for v in position)
        camera.look_at = tuple(float(v) for v in look_at)
        camera.up = UP_VECTORS[world_up]

    def set_legend(self, markdown: str) -> None:
        self._legend.content = markdown

    def set_trajectory(self, name: str, centres: np.ndarray, color: tuple[int, int, int]) -> None:
        """A polyline through camera centres [N, 3] (world, metres)."""
        centres = np.asarray(centres, dtype=np.float32)
        centres = centres[np.isfinite(centres).all(axis=1)]
        if len(centres) < 2:
            return
        segments = np.stack([centres[:-1], centres[1:]], axis=1)
        self._server.scene.add_line_segments(f"/trajectory/{name}", segments, color, thickness=3.0,
                                             thickness_units="screen")

    def set_camera(self, pose: CameraPose, image: np.ndarray | None = None) -> None:
        """The current camera's frustum (with the frame's thumbnail when given, uint8 [H, W, 3])."""
        self._server.scene.add_camera_frustum("/camera/current", fov=pose.fov_y_rad, aspect=pose.aspect, scale=0.15,
                                              color=(230, 60, 40), image=image, wxyz=pose.wxyz, position=pose.position)

    def set_keyframes(self, poses: list[CameraPose]) -> None:
        """Small frustums at the keyframes, and the slider of the keyframe to jump to."""
        self._keyframes = list(poses)
        for i, pose in enumerate(poses):
            self._server.scene.add_camera_frustum(f"/keyframes/{i}", fov=pose.fov_y_rad, aspect=pose.aspect, scale=0.06,
                                                  color=(90, 90, 200), wxyz=pose.wxyz, position=pose.position)
        if poses:
            self._keyframe.max = max(len(poses) - 1, 1)
            self._keyframe.disabled = self._jump.disabled = False

    def _jump_to_keyframe(self, client) -> None:
        if not self._keyframes or client is None:
            return
        pose = self._keyframes[min(int(self._keyframe.value), len(self._keyframes) - 1)]
        client.camera.wxyz = pose.wxyz
        client.camera.position = pose.position

    def set_frame_images(self, measured: np.ndarray, rendered: np.ndarray) -> None:
        """The current frame and the map's render at its pose, side by side (float [H, W, 3] in [0, 1])."""
        pair = side_by_side(measured, rendered)
        if self._images is None:
            self._images = self._server.gui.add_image(pair, label="frame | render", format="jpeg")
        else:
            self._images.image = pair

    def set_stats(self, lines: dict[str, str]) -> None:
        self._stats.content = f"**{self.title}**<br>" + "<br>".join(f"{k}: {v}" for k, v in lines.items())


def open_viewer(port: int, host: str = LOCALHOST, title: str = "neds_slam", *, host_option: str = "--host",
                port_option: str = "--port") -> MapViewer:
    """Start the viewer and print where to open it (`host_option`, `port_option`: the command's options)."""
    viewer = MapViewer(port=port, host=host, title=title, host_option=host_option, port_option=port_option)
    print(f"viewer: open {viewer.url} (from another machine: ssh -L {viewer.port}:localhost:{viewer.port} HOST)")
    return viewer
