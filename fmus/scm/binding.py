"""ctypes binding of the SCM C core (``fmus/scm/scm.c``) for tests and benchmarks.

The shared object is built with gcc on first use into a cache directory keyed
by the SHA-256 of ``scm.c`` and ``scm.h`` (``$XDG_CACHE_HOME/rover-cosim/scm``
or ``~/.cache/rover-cosim/scm``; ``ROVER_COSIM_SCM_CACHE`` overrides it), so a
changed source is rebuilt and an unchanged one is only loaded: call
``load()`` (or create a ``Terrain``) before any timed region.

Frames and units as in ``scm.h``: SI, one inertial frame with z up; a wheel's
pose is its centre, unit spin axis and rotation angle about that axis, its
velocity the centre's velocity and the angular velocity; forces on the wheel
and torques about its centre come back in the inertial frame.
"""

from __future__ import annotations

import ctypes as C
import dataclasses
import hashlib
import math
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

_HERE = Path(__file__).resolve().parent
_SOURCES = (_HERE / "scm.c", _HERE / "scm.h")
_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror")

Vec3 = C.c_double * 3


class _Soil(C.Structure):
    _fields_ = [(n, C.c_double) for n in
                ("k_phi", "k_c", "n", "cohesion", "phi", "k_janosi", "K_elastic", "R_damping",
                 "R_shear")]


_HEIGHT_FN = C.CFUNCTYPE(C.c_double, C.c_double, C.c_double, C.c_void_p)


class _Config(C.Structure):
    _fields_ = [
        ("cell", C.c_double), ("x_origin", C.c_double), ("y_origin", C.c_double),
        ("soil", _Soil), ("height_fn", _HEIGHT_FN), ("height_user", C.c_void_p),
        ("height_array", C.POINTER(C.c_double)),
        ("i0", C.c_int), ("j0", C.c_int), ("nx", C.c_int), ("ny", C.c_int),
        ("bulldozing", C.c_int), ("erosion_angle", C.c_double),
        ("erosion_iterations", C.c_int),
    ]


class _Geometry(C.Structure):
    _fields_ = [("radius", C.c_double), ("width", C.c_double), ("n_grousers", C.c_int),
                ("grouser_height", C.c_double), ("grouser_thickness", C.c_double)]


class _State(C.Structure):
    _fields_ = [("centre", Vec3), ("axis", Vec3), ("angle", C.c_double),
                ("velocity", Vec3), ("omega", Vec3)]


class _Wrench(C.Structure):
    _fields_ = [("force", Vec3), ("torque", Vec3), ("sinkage", C.c_double),
                ("area", C.c_double), ("n_contact", C.c_int), ("n_visited", C.c_int)]


class _Kinked(C.Structure):
    _fields_ = [(n, C.c_double) for n in
                ("alpha_0", "alpha_1", "alpha_2", "x_kink1", "x_kink2", "w_kink")]


def _cache_dir() -> Path:
    env = os.environ.get("ROVER_COSIM_SCM_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rover-cosim" / "scm"


def _source_hash() -> str:
    h = hashlib.sha256()
    for path in _SOURCES:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    h.update(" ".join(_FLAGS).encode())
    return h.hexdigest()[:16]


def shared_object() -> Path:
    """Path of the shared object for the current sources, built if missing."""
    target = _cache_dir() / f"libscm-{_source_hash()}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        subprocess.run(["gcc", *_FLAGS, str(_HERE / "scm.c"), "-o", tmp, "-lm"],
                       check=True, capture_output=True, text=True)
        os.replace(tmp, target)   # atomic: concurrent builders race harmlessly
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


_LIB: C.CDLL | None = None


def load() -> C.CDLL:
    """The loaded library (built on first call)."""
    global _LIB
    if _LIB is None:
        lib = C.CDLL(str(shared_object()))
        lib.scm_soil_default.restype = _Soil
        lib.scm_config_default.restype = _Config
        lib.scm_create.restype = C.c_void_p
        lib.scm_create.argtypes = [C.POINTER(_Config)]
        lib.scm_destroy.argtypes = [C.c_void_p]
        lib.scm_add_wheel.argtypes = [C.c_void_p, C.POINTER(_Geometry)]
        lib.scm_evaluate.argtypes = [C.c_void_p, C.c_int, C.POINTER(_State), C.c_double,
                                     C.POINTER(_Wrench)]
        lib.scm_commit.argtypes = [C.c_void_p, C.c_int, C.POINTER(_State), C.c_double,
                                   C.POINTER(_Wrench)]
        lib.scm_committed_time.restype = C.c_double
        lib.scm_committed_time.argtypes = [C.c_void_p]
        lib.scm_node_index.argtypes = [C.c_void_p, C.c_double, C.c_double,
                                       C.POINTER(C.c_int), C.POINTER(C.c_int)]
        lib.scm_node.argtypes = [C.c_void_p, C.c_int, C.c_int] + [C.POINTER(C.c_double)] * 4
        lib.scm_node_count.argtypes = [C.c_void_p]
        lib.scm_node_at.argtypes = [C.c_void_p, C.c_int, C.POINTER(C.c_int), C.POINTER(C.c_int)]
        lib.scm_volume_change.restype = C.c_double
        lib.scm_volume_change.argtypes = [C.c_void_p]
        lib.scm_height_kinked.restype = C.c_double
        lib.scm_height_kinked.argtypes = [C.c_double, C.c_double, C.c_void_p]
        _LIB = lib
    return _LIB


@dataclasses.dataclass(frozen=True)
class Soil:
    """Soil parameters; the defaults are those of Project Chrono's Curiosity and
    Viper SCM demos (``demo_ROBOT_Curiosity_SCM.cpp``, ``demo_ROBOT_Viper_SCM.cpp``)."""

    k_phi: float = 0.82e6        # N/m^(n+2), (3.32)
    k_c: float = 0.14e4          # N/m^(n+1), (3.32)
    n: float = 1.0               # 1, (3.32)
    cohesion: float = 170.0      # Pa, (3.33)
    phi: float = math.radians(35.0)   # rad, (3.33)
    k_janosi: float = 0.0178     # m, (3.34)
    K_elastic: float = 2e8       # Pa/m, node stiffness (Chrono)
    R_damping: float = 3e4       # Pa.s/m, node damping (Chrono)
    R_shear: float = 0.0         # Pa.s/m, viscous shear against the tangential slip (not in Chrono)

    def bekker_modulus(self, width: float) -> float:
        """k_c/b + k_phi of (3.32) for a plate (wheel) of width b [N/m^(n+2)]."""
        return self.k_c / width + self.k_phi


@dataclasses.dataclass(frozen=True)
class KinkedProfile:
    """The plants' ground profile (``Terrain.height``): slopes alpha_0..2 [rad]
    with rounded kinks at x_kink1, x_kink2 [m] over w_kink [m]."""

    alpha_0: float = 0.0
    alpha_1: float = 0.0
    alpha_2: float = 0.0
    x_kink1: float = 0.0
    x_kink2: float = 0.0
    w_kink: float = 0.1


@dataclasses.dataclass(frozen=True)
class WheelState:
    """Pose and velocity of a wheel, inertial frame (see ``scm.h``)."""

    centre: Sequence[float]
    axis: Sequence[float] = (0.0, 1.0, 0.0)
    angle: float = 0.0
    velocity: Sequence[float] = (0.0, 0.0, 0.0)
    omega: Sequence[float] = (0.0, 0.0, 0.0)

    def _c(self) -> _State:
        return _State(Vec3(*self.centre), Vec3(*self.axis), self.angle,
                      Vec3(*self.velocity), Vec3(*self.omega))


@dataclasses.dataclass(frozen=True)
class Wrench:
    force: np.ndarray    # N, on the wheel, inertial frame
    torque: np.ndarray   # N.m, about the wheel centre, inertial frame
    sinkage: float       # m, max of h_ref - z_low over the patch
    area: float          # m^2, horizontal area of the patch
    n_contact: int
    n_visited: int


def _wrench(w: _Wrench) -> Wrench:
    return Wrench(np.array(w.force[:]), np.array(w.torque[:]), w.sinkage, w.area,
                  w.n_contact, w.n_visited)


class Terrain:
    """An SCM terrain. Exactly one height source: ``flat`` (a height [m]),
    ``height`` (a Python callable (x, y) -> z, slow: for tests), ``kinked``
    (a KinkedProfile, evaluated in C) or ``height_array`` ((array[ny, nx],
    i0, j0): node (i, j) takes array[j - j0, i - i0], clamped at the edges).
    Bulldozing (off by default) raises the compacted volume at the rut's rims,
    which then erode to erosion_angle [rad] (default: the soil's phi) in
    erosion_iterations sweeps per commit."""

    def __init__(self, *, cell: float = 0.01, soil: Soil = Soil(),
                 origin: tuple[float, float] = (0.0, 0.0), bulldozing: bool = False,
                 erosion_angle: float | None = None, erosion_iterations: int = 10,
                 flat: float | None = None, height: Callable[[float, float], float] | None = None,
                 kinked: KinkedProfile | None = None,
                 height_array: tuple[np.ndarray, int, int] | None = None):
        self._lib = load()
        if sum(s is not None for s in (flat, height, kinked, height_array)) != 1:
            raise ValueError("give exactly one of flat, height, kinked, height_array")
        cfg = self._lib.scm_config_default()
        cfg.cell = cell
        cfg.x_origin, cfg.y_origin = origin
        cfg.soil = _Soil(*(getattr(soil, f.name) for f in dataclasses.fields(Soil)))
        cfg.bulldozing = int(bulldozing)
        cfg.erosion_angle = soil.phi if erosion_angle is None else erosion_angle
        cfg.erosion_iterations = erosion_iterations
        self._keep: list[object] = []
        if flat is not None:
            height_array = (np.array([[flat]], dtype=float), 0, 0)
        if height is not None:
            fn = _HEIGHT_FN(lambda x, y, _u: float(height(x, y)))
            self._keep.append(fn)
            cfg.height_fn = fn
        elif kinked is not None:
            prof = _Kinked(*(getattr(kinked, f.name) for f in dataclasses.fields(KinkedProfile)))
            self._keep.append(prof)
            cfg.height_fn = C.cast(self._lib.scm_height_kinked, _HEIGHT_FN)
            cfg.height_user = C.cast(C.pointer(prof), C.c_void_p)
        else:
            arr, i0, j0 = height_array
            arr = np.ascontiguousarray(arr, dtype=float)
            cfg.height_array = arr.ctypes.data_as(C.POINTER(C.c_double))
            cfg.i0, cfg.j0 = i0, j0
            cfg.ny, cfg.nx = arr.shape
            self._keep.append(arr)
        ptr = self._lib.scm_create(C.byref(cfg))
        if not ptr:
            raise ValueError("scm_create refused the configuration")
        self._ptr = C.c_void_p(ptr)
        self.cell = cell
        self.soil = soil
        self.n_wheels = 0

    def __del__(self):
        ptr = getattr(self, "_ptr", None)
        if ptr:
            self._lib.scm_destroy(ptr)
            self._ptr = None

    def add_wheel(self, radius: float = 0.125, width: float = 0.110, n_grousers: int = 0,
                  grouser_height: float = 0.0, grouser_thickness: float = 0.004) -> int:
        idx = self._lib.scm_add_wheel(self._ptr, C.byref(_Geometry(
            radius, width, n_grousers, grouser_height, grouser_thickness)))
        if idx < 0:
            raise ValueError(f"scm_add_wheel refused the geometry ({idx})")
        self.n_wheels += 1
        return idx

    def evaluate(self, wheel: int, state: WheelState, t: float) -> Wrench:
        out = _Wrench()
        rc = self._lib.scm_evaluate(self._ptr, wheel, C.byref(state._c()), t, C.byref(out))
        if rc != 0:
            raise ValueError(f"scm_evaluate: error {rc}")
        return _wrench(out)

    def commit(self, states: Sequence[WheelState], t: float) -> list[Wrench]:
        """Commit the step ending at t; returns each wheel's wrench at t as
        evaluate() gave it just before the commit (bit for bit)."""
        arr = (_State * len(states))(*(s._c() for s in states))
        out = (_Wrench * max(len(states), 1))()
        rc = self._lib.scm_commit(self._ptr, len(states), arr, t, out)
        if rc != 0:
            raise ValueError(f"scm_commit: error {rc}")
        return [_wrench(out[k]) for k in range(len(states))]

    @property
    def committed_time(self) -> float:
        return self._lib.scm_committed_time(self._ptr)

    def node_index(self, x: float, y: float) -> tuple[int, int]:
        i, j = C.c_int(), C.c_int()
        self._lib.scm_node_index(self._ptr, x, y, C.byref(i), C.byref(j))
        return i.value, j.value

    def node(self, i: int, j: int) -> dict:
        """State of node (i, j): h0, h_ref, s_pl [m], shear (3,) [m], stored (bool)."""
        h0, h_ref, s_pl, shear = C.c_double(), C.c_double(), C.c_double(), Vec3()
        stored = self._lib.scm_node(self._ptr, i, j, C.byref(h0), C.byref(h_ref),
                                    C.byref(s_pl), shear)
        return {"h0": h0.value, "h_ref": h_ref.value, "s_pl": s_pl.value,
                "shear": np.array(shear[:]), "stored": bool(stored)}

    def nodes(self) -> np.ndarray:
        """Stored nodes as a structured array (i, j, h0, h_ref, s_pl)."""
        n = self._lib.scm_node_count(self._ptr)
        out = np.zeros(n, dtype=[("i", int), ("j", int), ("h0", float), ("h_ref", float),
                                 ("s_pl", float)])
        i, j = C.c_int(), C.c_int()
        for k in range(n):
            self._lib.scm_node_at(self._ptr, k, C.byref(i), C.byref(j))
            nd = self.node(i.value, j.value)
            out[k] = (i.value, j.value, nd["h0"], nd["h_ref"], nd["s_pl"])
        return out

    def volume_change(self) -> float:
        """cell^2 * sum(h_ref - s_pl - h0) over the stored nodes [m^3]."""
        return self._lib.scm_volume_change(self._ptr)
