"""Every software default in one place, as `hw/gng_spec.toml` is for the hardware.

Each group of settings is a frozen dataclass whose field defaults are the defaults; the command
line (argparse) and the layout file's TOML tables read them from here (`default_of`), so a value
is never written twice. Each dataclass checks itself, so a bad value fails before any work starts.
This module is the ground floor: it imports nothing of the camera software but its errors.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from discmahn.errors import InputError

# Size limits, checked before anything is allocated (a 20000x20000 map would take gigabytes).
MAX_VIEW_PX = 4096 * 4096  # pixels in one camera's view
MAX_MAP_PX = 8192 * 8192  # pixels in the whole mapped area
# D-A* asks a camera part again from a second entry only when that entry arrives more than this share
# cheaper than the part's first expansion reached it (planning/dastar.py): 0 is exact A* over the
# transition points (2-3.6x the requests on Moving AI maps at 2 px), 0.15 kept the longest path within
# 1.04 of the optimum on ht_chantry, den312d and maze-128-128-2 at 1.2-1.3x the requests of never asking again.
DASTAR_REOPEN_MARGIN = 0.15
FIRST_PORT = 7450  # `network layout`: camera I listens on tcp/127.0.0.1:FIRST_PORT + I (as examples/builtin-3x3.toml)


@dataclass(frozen=True)
class GngParams:
    """NeuPy GrowingNeuralGas parameters; the defaults are NeuPy's except the paper's three.

    The paper uses n_start_nodes=2, max_nodes=1000 and a node every 100 updates.
    """

    n_start_nodes: int = 2
    max_nodes: int = 1000
    n_iter_before_neuron_added: int = 100
    step: float = 0.2
    neighbour_step: float = 0.05
    max_edge_age: int = 100
    after_split_error_decay_rate: float = 0.5
    error_decay_rate: float = 0.995
    min_distance_for_update: float = 0.0

    def check(self) -> None:
        """InputError for parameters NeuPy's rule cannot run with."""
        for name in ("n_start_nodes", "max_nodes", "n_iter_before_neuron_added", "max_edge_age"):
            if not _is_int(getattr(self, name)):
                raise InputError(f"{name} must be an integer, got {getattr(self, name)!r}")
        if self.n_start_nodes < 2:
            raise InputError("n_start_nodes must be at least 2")
        if self.max_nodes < self.n_start_nodes:
            raise InputError("max_nodes must be at least n_start_nodes")
        if self.n_iter_before_neuron_added < 1 or self.max_edge_age < 1:
            raise InputError("n_iter_before_neuron_added and max_edge_age must be at least 1")
        for name in ("step", "neighbour_step", "after_split_error_decay_rate", "error_decay_rate"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise InputError(f"{name} must be in (0, 1], got {value}")
        if not (math.isfinite(self.min_distance_for_update) and self.min_distance_for_update >= 0):
            raise InputError(f"min_distance_for_update must be finite and >= 0, got {self.min_distance_for_update}")


@dataclass(frozen=True)
class CameraGrid:
    """The paper's camera layout: a rows x cols grid of 640x480 views sharing 20-pixel overlaps."""

    rows: int = 3
    cols: int = 3
    view: tuple[int, int] = (640, 480)
    overlap: int = 20


@dataclass(frozen=True)
class MappingOptions:
    """Everything that shapes the graphs besides the map and the layout."""

    epochs: int = 20  # the paper's Tables 1 and 2 run 20 epochs
    growth_rounds: int = 4  # ... or fewer: training ends after this many times the updates that grow every node (0: all)
    params: GngParams = field(default_factory=GngParams)
    seed: int = 0
    border: int | None = None  # None: as wide as each overlap
    clearance: float = 0.0  # robot radius in pixels
    gng_scale: float | None = None  # None: views shrink to ~160 px across, as the paper's 25% of 640x480
    attach_k: int = 6  # waypoints each transition point joins (nearest it can see)
    sight_k: int = 16  # each waypoint is also joined to those of its k nearest it sees (0: GNG edges only)
    corner_waypoints: bool = True  # a waypoint at convex obstacle corners, where shortest routes turn
    corner_spacing: int = 3  # ... no two of them closer than this (px, Chebyshev; 1: every corner)
    corner_tolerance: float = 0.0  # > 0: instead, the corners of obstacle outlines simplified to this (px)
    min_component_px: int = 64  # free components at least this big get a waypoint
    max_waypoints: int | None = None  # a camera's waypoints at most (None: no cap; the GNG gets what corners leave)

    def __post_init__(self) -> None:
        """Refuse bad options at once, before any view is rendered or segmented."""
        self.params.check()
        check_seed(self.seed)
        for name in ("epochs", "growth_rounds", "border", "attach_k", "sight_k", "corner_spacing", "min_component_px",
                     "max_waypoints"):
            value = getattr(self, name)
            if value is not None and not _is_int(value):
                raise InputError(f"{name} must be an integer, got {value!r}")
        for name, value, low in (("epochs", self.epochs, 0), ("growth_rounds", self.growth_rounds, 0), ("border", self.border, 1),
                                 ("attach_k", self.attach_k, 1), ("sight_k", self.sight_k, 0),
                                 ("corner_spacing", self.corner_spacing, 1),
                                 ("min_component_px", self.min_component_px, 1),
                                 ("max_waypoints", self.max_waypoints, 1)):
            if value is not None and value < low:
                raise InputError(f"{name} must be at least {low}, got {value}")
        if not (math.isfinite(self.clearance) and self.clearance >= 0):
            raise InputError(f"clearance must be a finite number of pixels >= 0, got {self.clearance}")
        if not (math.isfinite(self.corner_tolerance) and self.corner_tolerance >= 0):
            raise InputError(f"corner_tolerance must be a finite number of pixels >= 0, got {self.corner_tolerance}")
        if self.gng_scale is not None and not (math.isfinite(self.gng_scale) and 0 < self.gng_scale <= 1):
            raise InputError(f"gng_scale must be in (0, 1], got {self.gng_scale}")


@dataclass(frozen=True)
class NetworkOptions:
    """How the networked cameras talk (the layout file's `[network]` table)."""

    timeout_ms: float = 500.0  # a request not answered by then fails
    startup_timeout_s: float = 120.0  # how long `network up` waits for every camera
    allow_remote: bool = False  # without it, only loopback endpoints are accepted


@dataclass(frozen=True)
class LiveOptions:
    """The living map (issue 8): frame rate, change detection, static versus transient, local repair."""

    fps: float = 10.0  # frames each camera gets per second
    persist_s: float = 1.0  # a change joins the map after it stayed this long; shorter ones are transient
    tile_px: int = 32  # change detection compares the views tile by tile
    change_level: float = 24.0  # grey levels a 5x5-smoothed pixel must move to count as changed
    change_min_px: int = 12  # changed pixels a tile needs before it counts as changed
    seg_margin_px: int = 12  # context round the changed pixels that mean shift sees (its spatial radius + 4)
    relearn_margin_px: int = 24  # the GNG relearns the changed pixels plus this margin
    relearn_epochs: int = 4  # epochs of the local GNG (more when the area needs more nodes)
    blank_std: float = 4.0  # a frame whose grey levels vary less than this is a covered or blinded camera
    stall_s: float = 5.0  # a frame source that delivers nothing this long has stalled
    transient_ttl_s: float = 0.5  # a published transient obstacle lapses this long after its frame

    def __post_init__(self) -> None:
        for name in ("fps", "change_level", "blank_std", "stall_s", "transient_ttl_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        if isinstance(self.persist_s, bool) or not isinstance(self.persist_s, numbers.Real) or not (
                math.isfinite(self.persist_s) and self.persist_s >= 0):
            raise InputError(f"persist_s must be a finite number >= 0, got {self.persist_s!r}")
        for name, low in (("tile_px", 4), ("change_min_px", 1), ("seg_margin_px", 0), ("relearn_margin_px", 1),
                          ("relearn_epochs", 1)):
            value = getattr(self, name)
            if not _is_int(value) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}")


@dataclass(frozen=True)
class AccelOptions:
    """The accelerator's software-side settings and the Zynq-7000 access costs its cost model uses
    (the hardware's own constants are in hw/gng_spec.toml)."""

    lanes: int = 16  # distance lanes of the backend `map --backend model|rtl` builds
    clock_mhz: float = 100.0
    write_ns: float = 160.0  # one 32-bit MMIO write, Cortex-A9 to PL (UG585 Table 22-8: under 25 MB/s)
    read_ns: float = 300.0  # one MMIO read round trip through the GP port
    pynq_mmio_us: float = 20.0  # one access through PYNQ's Python MMIO (tens of microseconds)
    irq_us: float = 20.0  # the loop's epoch irq reaching a C driver through Linux UIO (tens of us): an estimate
    pynq_irq_us: float = 300.0  # the irq reaching PYNQ's Python asyncio Interrupt.wait (hundreds of us): an estimate
    a9_slowdown: float = 10.0  # Cortex-A9 (667 MHz) time over this x86's for the same code: an estimate


def default_of(cls: type, name: str):
    """The default of one dataclass field, for argparse and TOML readers."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            return f.default_factory()
    raise KeyError(f"{cls.__name__} has no field {name}")


def read_toml(path: Path, what: str) -> dict:
    """A TOML file's document, or the one-line InputError that says why not (`what` names the
    kind of file: "layout", "events")."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read {what} ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None


REQUIRED = object()  # `typed`'s default for a field that must be there
_TYPE_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string", list: "a list"}


def typed(table: dict, key: str, kind: type, default: object = REQUIRED, where: str = "") -> object:
    """table[key] from a TOML file, checked against its type: TOML keeps types, so a string, a
    float or a boolean where an integer belongs is the user's slip, never read as one (a float
    field takes an integer; a boolean is never a number). `default` when the key is absent."""
    if key not in table:
        if default is REQUIRED:
            raise InputError(f"{where} needs {_TYPE_NAMES[kind]} {key}")
        return default
    value = table[key]
    if kind is bool:
        ok = isinstance(value, bool)
    else:
        ok = not isinstance(value, bool) and isinstance(value, (int, float) if kind is float else kind)
    if not ok:
        raise InputError(f"{where} {key} must be {_TYPE_NAMES[kind]}, not {value!r}")
    return value


def check_seed(seed: object) -> None:
    """Seeds are non-negative integers (NumPy's SeedSequence refuses negative ones)."""
    if not _is_int(seed) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


@dataclass(frozen=True)
class RobotOptions:
    """The simulated AGVs (issue 9): body, marker, drive limits, tracking controller, fail-safe.

    The marker is an ArUco 4x4 marker (6x6 cells with its black border) inscribed in the round
    white body: 16 px across is 2.7 px per cell, which OpenCV's detector still finds in every
    frame with sub-pixel corners; its corners lie 11.3 px from the centre, inside a 13 px body.
    """

    radius_px: float = 13.0  # round body; also what must stay clear of obstacles and other bodies
    marker_px: int = 16  # side of the ArUco marker on top
    dictionary: str = "DICT_4X4_50"  # OpenCV's predefined ArUco dictionary: marker ids 0..49
    max_speed_px_s: float = 120.0
    max_accel_px_s2: float = 240.0
    max_turn_rad_s: float = 4.0
    lookahead_px: float = 12.0  # pure pursuit's shortest look-ahead (slow, in turns)
    lookahead_s: float = 0.15  # ... and its look-ahead at speed: this many seconds of driving
    failsafe_s: float = 0.3  # a robot that hears nothing from its camera this long stops
    substeps: int = 5  # physics steps per frame

    def __post_init__(self) -> None:
        for name in ("radius_px", "max_speed_px_s", "max_accel_px_s2", "max_turn_rad_s", "lookahead_px", "lookahead_s",
                     "failsafe_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        for name, low in (("marker_px", 8), ("substeps", 1)):
            value = getattr(self, name)
            if not _is_int(value) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
        if self.marker_px * math.sqrt(0.5) >= self.radius_px:
            raise InputError(f"a {self.marker_px} px marker does not fit on a body of radius {self.radius_px} px")


@dataclass(frozen=True)
class TrafficOptions:
    """How the cameras coordinate many robots (issue 9): the roadmap grid and the reservations."""

    grid_px: int = 10  # roadmap nodes on this pitch; one plan step moves one node
    node_margin_px: float = 4.0  # a node needs the robot radius plus this to the nearest obstacle
    conflict_margin_px: float = 10.0  # two robots' nodes conflict closer than 2 radii plus this
    corridor_px: float = 60.0  # the space-time search keeps within this of the D-A* route
    max_expansions: int = 60000  # a space-time search gives up (retried later) past this
    retry_s: float = 1.0  # a robot with no plan tries again after this
    reach_px: float = 4.0  # a robot has reached a node this close to it
    route_epochs: int = 6  # GNG epochs of the waypoint graphs the D-A* routes go over (0: no routes)

    def __post_init__(self) -> None:
        for name, low in (("grid_px", 1), ("max_expansions", 1), ("route_epochs", 0)):
            value = getattr(self, name)
            if not _is_int(value) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
        for name in ("node_margin_px", "conflict_margin_px", "corridor_px", "retry_s", "reach_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
