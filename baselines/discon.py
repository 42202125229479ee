"""A small ctypes host for Bladed-style DISCON controller libraries (ROSCO's ``libdiscon.so``).

The Bladed external-controller interface is one C function,
``DISCON(float *avrSWAP, int *aviFAIL, char *accINFILE, char *avcOUTNAME, char *avcMSG)``, called once per
control step with a single-precision "swap" array that carries the measurements in and the demands out.
:class:`Discon` owns one private copy of the library and one swap array:

* every instance copies the ``.so`` into its own temporary directory, so two instances in one process
  (or an instance and its reset) never share the Fortran ``SAVE`` state of one loaded image; the
  runtime libraries it needs (``site-packages/rosco.libs``) are preloaded with ``RTLD_GLOBAL`` so the
  copy resolves them without its ``$ORIGIN`` run path;
* every path the controller will open (the DISCON.IN file, and the performance table / open-loop
  file / external DLL it names) is checked in Python before the first call: a missing file inside
  the library is a Fortran runtime error that ends the whole host process;
* file descriptor 1 is redirected around each call (the library prints a banner and warnings with
  Fortran ``WRITE(*,*)``, which bypasses ``sys.stdout``);
* :meth:`reset` unloads the copy and loads a fresh one (the only way to clear ROSCO's state).

Record numbers below are the 1-based numbers of the Bladed user manual, appendix A ("external
controller interface"), as used by OpenFAST ServoDyn and ROSCO; the Python index is ``record - 1``.
"""
from __future__ import annotations

import ctypes
import importlib.util
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

INSTALL_HINT = ('the ROSCO controller library is not installed: pip install "wind-turbine-wake[rosco]" '
                '(or pip install --no-deps rosco==2.10.6)')

# ---- swap array records: the simulator writes these (inputs to the controller) -----------------
R_STATUS = 1                 # 0 first call, 1 running, -1 last call (-8 write / -9 read restart files)
R_TIME = 2                   # current simulation time [s]
R_DT = 3                     # communication interval (control period) [s]
R_PITCH1 = 4                 # blade 1 pitch angle [rad] (measured)
R_PITCH_SETPOINT = 5         # below-rated pitch angle set-point [rad]
R_PITCH_MIN = 6              # minimum pitch angle [rad]
R_PITCH_MAX = 7              # maximum pitch angle [rad]
R_PITCH_RATE_MIN = 8         # minimum pitch rate (most negative) [rad/s]
R_PITCH_RATE_MAX = 9         # maximum pitch rate [rad/s]
R_PITCH_ACTUATOR = 10        # pitch actuator type: 0 = position demand (ROSCO refuses anything else)
R_SHAFT_POWER = 14           # measured shaft (mechanical) power [W]
R_ELECTRICAL_POWER = 15      # measured electrical power [W]
R_GEN_SPEED_MIN = 17         # minimum generator speed [rad/s]
R_GEN_SPEED_OPT_MAX = 18     # optimal-mode maximum generator speed [rad/s]
R_GEN_SPEED_RATED = 19       # demanded generator speed above rated [rad/s]
R_GEN_SPEED = 20             # measured generator speed [rad/s HSS]
R_ROTOR_SPEED = 21           # measured rotor speed [rad/s LSS]
R_GEN_TORQUE_RATED = 22      # demanded generator torque above rated [N m HSS]
R_GEN_TORQUE = 23            # measured generator torque [N m HSS]
R_YAW_ERROR = 24             # measured yaw error [rad]
R_HUB_WIND = 27              # hub-height horizontal wind speed [m/s]
R_PITCH_CONTROL = 28         # pitch control: 0 = collective, 1 = individual (ROSCO's IPC needs 1)
R_YAW_CONTROL = 29           # yaw control: 0 = yaw rate
R_ROOT_MOOP1 = 30            # blade 1 root out-of-plane bending moment [N m]
R_ROOT_MOOP2 = 31            # blade 2 root out-of-plane bending moment [N m]
R_ROOT_MOOP3 = 32            # blade 3 root out-of-plane bending moment [N m]
R_PITCH2 = 33                # blade 2 pitch angle [rad] (measured)
R_PITCH3 = 34                # blade 3 pitch angle [rad] (measured)
R_NACELLE_HEADING = 37       # nacelle yaw angle from North [rad]
R_MSG_SIZE = 49              # capacity of the MESSAGE argument [chars, incl. NUL]
R_INFILE_SIZE = 50           # length of the INFILE argument [chars, incl. NUL]
R_OUTNAME_SIZE = 51          # length of the OUTNAME argument [chars, incl. NUL]
R_TOWER_FA_ACC = 53          # tower-top fore-aft acceleration [m/s^2]
R_TOWER_SS_ACC = 54          # tower-top side-side acceleration [m/s^2]
R_AZIMUTH = 60               # rotor azimuth of blade 1 [rad] (0 = blade 1 up)
R_N_BLADES = 61              # number of blades
R_LOG_MAX = 62               # maximum number of logging values the host accepts
R_LOG_START = 63             # record number where logging output starts
R_OUTNAME_MAX = 64           # capacity of the OUTNAME argument [chars]
R_ROOT_MIP1 = 69             # blade 1 root in-plane bending moment [N m]
R_ROOT_MIP2 = 70             # blade 2 root in-plane bending moment [N m]
R_ROOT_MIP3 = 71             # blade 3 root in-plane bending moment [N m]
R_NACELLE_NOD_ACC = 83       # nacelle nodding (pitch) angular acceleration [rad/s^2]
R_EXT_PLATFORM = 1001        # first of 18 platform motion records read when Ext_Interface = 1 (1001-1018)

# ---- records the controller writes (demands) ---------------------------------------------------
R_GEN_CONTACTOR = 35         # generator contactor status: 1 = main generator on
R_SHAFT_BRAKE = 36           # shaft brake status: 0 = off
R_YAW_TORQUE_DEMAND = 41     # demanded yaw actuator torque [N m]
R_PITCH1_DEMAND = 42         # demanded blade 1 pitch angle [rad] (individual pitch)
R_PITCH2_DEMAND = 43         # demanded blade 2 pitch angle [rad]
R_PITCH3_DEMAND = 44         # demanded blade 3 pitch angle [rad]
R_PITCH_DEMAND = 45          # demanded collective pitch angle [rad]
R_PITCH_RATE_DEMAND = 46     # demanded collective pitch rate [rad/s]
R_GEN_TORQUE_DEMAND = 47     # demanded generator torque [N m HSS]
R_YAW_RATE_DEMAND = 48       # demanded nacelle yaw rate [rad/s]
R_PITCH_OVERRIDE = 55        # pitch override: 0 = yes
R_TORQUE_OVERRIDE = 56       # torque override: 0 = yes
R_LOG_COUNT = 65             # number of logging values returned
R_LOAD_REQUEST = 79          # request for loads: 0 = none

SWAP_SIZE = 4096             # ROSCO reads up to 1018 (Ext_Interface) and copies 1..2000 for Ext_Mode
MSG_SIZE = 1024              # avcMSG buffer

#: the names accepted by :meth:`Discon.call` (inputs) and their records
INPUTS = {
    "time": R_TIME, "dt": R_DT, "pitch_setpoint": R_PITCH_SETPOINT, "pitch_min": R_PITCH_MIN,
    "pitch_max": R_PITCH_MAX, "pitch_rate_min": R_PITCH_RATE_MIN, "pitch_rate_max": R_PITCH_RATE_MAX,
    "shaft_power": R_SHAFT_POWER, "power": R_ELECTRICAL_POWER, "generator_speed_min": R_GEN_SPEED_MIN,
    "generator_speed_rated": R_GEN_SPEED_RATED, "generator_speed": R_GEN_SPEED, "rotor_speed": R_ROTOR_SPEED,
    "generator_torque_rated": R_GEN_TORQUE_RATED, "generator_torque": R_GEN_TORQUE, "yaw_error": R_YAW_ERROR,
    "hub_wind": R_HUB_WIND, "nacelle_heading": R_NACELLE_HEADING, "tower_acceleration": R_TOWER_FA_ACC,
    "tower_ss_acceleration": R_TOWER_SS_ACC, "azimuth": R_AZIMUTH, "nacelle_nod_acceleration": R_NACELLE_NOD_ACC,
}
#: three-blade inputs: name -> the records of blades 1, 2, 3
BLADE_INPUTS = {
    "pitch": (R_PITCH1, R_PITCH2, R_PITCH3),
    "root_flap_moment": (R_ROOT_MOOP1, R_ROOT_MOOP2, R_ROOT_MOOP3),
    "root_edge_moment": (R_ROOT_MIP1, R_ROOT_MIP2, R_ROOT_MIP3),
}
_PITCH_DEMANDS = np.array([R_PITCH1_DEMAND, R_PITCH2_DEMAND, R_PITCH3_DEMAND]) - 1


class DisconError(RuntimeError):
    """The controller returned aviFAIL < 0 (the message is the controller's own)."""


def rosco_library() -> Path:
    """Path of ``libdiscon.so`` in the installed ``rosco`` package (ImportError with the install command
    if it is missing)."""
    spec = importlib.util.find_spec("rosco")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(INSTALL_HINT)
    root = Path(next(iter(spec.submodule_search_locations)))
    for name in ("libdiscon.so", "libdiscon.dylib", "libdiscon.dll"):
        if (root / "lib" / name).is_file():
            return root / "lib" / name
    raise ImportError(f"{INSTALL_HINT}; the rosco package at {root} has no lib/libdiscon.so")


_PRELOADED: dict[str, ctypes.CDLL] = {}


def _preload_runtime(library: Path) -> None:
    """Load the runtime libraries bundled beside ``library`` (auditwheel's ``<pkg>.libs``) with RTLD_GLOBAL,
    dependencies first, so that a copy of the library elsewhere resolves them by soname."""
    candidates = [library.parent.parent.parent / "rosco.libs", library.parent.parent / "rosco.libs"]
    libs = next((d for d in candidates if d.is_dir()), None)
    if libs is None:
        return
    # gfortran buffers unit 6 when it is not a terminal; unbuffered, every banner line is written while the
    # descriptor is redirected (read once, when libgfortran initialises)
    os.environ.setdefault("GFORTRAN_UNBUFFERED_PRECONNECTED", "y")
    files = sorted(libs.iterdir(), key=lambda p: (not p.name.startswith(("libquadmath", "libmvec")), p.name))
    for f in files:
        if ".so" in f.name and str(f) not in _PRELOADED:
            _PRELOADED[str(f)] = ctypes.CDLL(str(f), mode=ctypes.RTLD_GLOBAL)


def _dlclose(handle: int) -> None:
    import _ctypes
    close = getattr(_ctypes, "dlclose", None) or getattr(_ctypes, "FreeLibrary", None)
    if close is not None:
        close(handle)


_KEY = re.compile(r"^\s*(\S+)\s+(\S+)")


def read_discon_in(path: str | os.PathLike) -> dict[str, str]:
    """The ``value  ! Name - comment`` entries of a DISCON.IN file as {Name: first value token}."""
    out: dict[str, str] = {}
    for line in Path(path).read_text(errors="replace").splitlines():
        m = _KEY.match(line)
        if not m or line.lstrip().startswith(("!", "#")) or "!" not in line:
            continue
        name = line.split("!", 1)[1].strip().split()
        if name:
            out.setdefault(name[0].rstrip(":-"), m.group(1).strip("\"'"))
    return out


def check_infile(infile: str | os.PathLike) -> Path:
    """Validate a DISCON.IN and every file it makes the controller open; returns its absolute path.

    Raises FileNotFoundError naming the missing path (the library itself would abort the process)."""
    p = Path(infile).expanduser().resolve()
    if not p.is_file():
        raise FileNotFoundError(f"DISCON input file not found: {p}")
    keys = read_discon_in(p)
    if "PC_ControlMode" not in keys and "VS_ControlMode" not in keys:
        raise ValueError(f"{p} does not look like a ROSCO DISCON.IN (no PC_ControlMode / VS_ControlMode entry)")

    def flag(name):
        try:
            return int(float(keys.get(name, "0")))
        except ValueError:
            return 0

    needed = [("PerfFileName", flag("WE_Mode") > 0), ("OL_Filename", flag("OL_Mode") > 0),
              ("DLL_FileName", flag("Ext_Mode") > 0), ("DLL_InFile", flag("Ext_Mode") > 0)]
    for key, used in needed:
        if not used:
            continue
        if key not in keys:
            raise ValueError(f"{p} enables a mode that needs {key}, but has no {key} entry")
        f = Path(keys[key])
        f = f if f.is_absolute() else p.parent / f  # ROSCO resolves relative paths from the DISCON.IN folder
        if not f.is_file():
            raise FileNotFoundError(f"{key} named in {p} not found: {f}")
    if flag("ZMQ_Mode") > 0:
        raise ValueError(f"{p} sets ZMQ_Mode > 0 (a ZeroMQ server would be needed); set it to 0")
    if len(str(p)) > 1000:
        raise ValueError(f"DISCON input path is longer than ROSCO's 1024-character buffer: {p}")
    return p


class Discon:
    """One Bladed-interface controller instance.

    Parameters
    ----------
    infile : path of the DISCON.IN (checked, with the files it names, before the library is loaded)
    library : path of the controller library (default: ROSCO's ``libdiscon.so`` from the ``rosco`` package)
    dt : control period [s] (record 3)
    n_blades : number of blades (record 61)
    individual_pitch : record 28 (1 = individual pitch demands; ROSCO's IPC requires it)
    constants : other records held fixed over a run, {record: value} (e.g. pitch limits)
    quiet : redirect file descriptor 1 to /dev/null during calls (the first call's output is kept in
        :attr:`banner`)

    ``call(status, inputs)`` writes the named inputs (see :data:`INPUTS`, :data:`BLADE_INPUTS`; integer
    keys are raw 1-based record numbers), calls the controller and returns the demands as a dict.
    The swap array stays as the controller left it between calls (as a host does), so inputs not given
    keep their previous value. Not thread-safe (the descriptor redirection is process-wide).
    """

    def __init__(self, infile, library=None, *, dt: float, n_blades: int = 3, individual_pitch: bool = True,
                 constants: Mapping[int, float] | None = None, quiet: bool = True):
        self.infile = check_infile(infile)
        self.library = Path(library).expanduser().resolve() if library is not None else rosco_library()
        if not self.library.is_file():
            raise FileNotFoundError(f"controller library not found: {self.library}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt = {dt} s must be positive")
        self.dt = float(dt)
        self.n_blades = int(n_blades)
        self.individual_pitch = bool(individual_pitch)
        self.constants = dict(constants or {})
        self.quiet = quiet
        self.banner = ""
        self.calls = 0
        self._dir = Path(tempfile.mkdtemp(prefix="discon-"))
        self._copy: Path | None = None
        self._dll = None
        self._generation = 0
        self._fd_saved = -1
        self._fd_null = -1
        self.swap = np.zeros(SWAP_SIZE, np.float32)
        self._swap_p = self.swap.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
        self._fail = ctypes.c_int32(0)
        self._infile_b = ctypes.create_string_buffer(str(self.infile).encode())
        self._outname_b = ctypes.create_string_buffer(str(self._dir / "discon").encode())
        self._msg = ctypes.create_string_buffer(MSG_SIZE)
        try:
            _preload_runtime(self.library)
            self._load()
        except BaseException:
            self.close()
            raise

    # ---- library lifetime ---------------------------------------------------------------------
    def _load(self) -> None:
        self._generation += 1
        self._copy = self._dir / f"{self.library.stem}-{self._generation}{self.library.suffix}"
        shutil.copyfile(self.library, self._copy)
        self._dll = ctypes.CDLL(str(self._copy), mode=ctypes.RTLD_LOCAL)
        f = self._dll.DISCON
        f.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int32), ctypes.c_char_p,
                      ctypes.c_char_p, ctypes.c_char_p]
        f.restype = None
        self._fn = f
        self._first = True
        self.calls = 0
        self._init_swap()

    def _unload(self) -> None:
        if getattr(self, "_dll", None) is not None:
            _dlclose(self._dll._handle)
            self._dll = None
            self._fn = None
        if getattr(self, "_copy", None) is not None:
            self._copy.unlink(missing_ok=True)
            self._copy = None

    def _init_swap(self) -> None:
        s = self.swap
        s[:] = 0.0
        s[R_DT - 1] = self.dt
        s[R_PITCH_ACTUATOR - 1] = 0.0
        s[R_PITCH_CONTROL - 1] = 1.0 if self.individual_pitch else 0.0
        s[R_N_BLADES - 1] = self.n_blades
        s[R_MSG_SIZE - 1] = MSG_SIZE
        s[R_INFILE_SIZE - 1] = len(self._infile_b)      # incl. the NUL, as OpenFAST passes it
        s[R_OUTNAME_SIZE - 1] = len(self._outname_b)
        s[R_OUTNAME_MAX - 1] = len(self._outname_b)
        s[R_LOG_MAX - 1] = 0
        s[R_LOG_START - 1] = 0
        s[R_GEN_CONTACTOR - 1] = 1.0
        for rec, v in self.constants.items():
            s[int(rec) - 1] = v

    def reset(self) -> None:
        """Unload the library copy and load a fresh one: all controller state is cleared; the next call
        must be a first call (status 0)."""
        self._check_open()
        self._unload()
        self._load()

    def close(self) -> None:
        """Unload the library and remove the private directory (idempotent)."""
        self._unload()
        if getattr(self, "_fd_null", -1) >= 0:
            os.close(self._fd_null)
            self._fd_null = -1
        if getattr(self, "_dir", None) is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def __enter__(self) -> Discon:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except (OSError, AttributeError, TypeError, ImportError):  # interpreter shutdown: modules may be gone
            pass

    def _check_open(self) -> None:
        if self._dir is None:
            raise RuntimeError("this Discon instance is closed")

    # ---- calls ----------------------------------------------------------------------------------
    def set_inputs(self, inputs: Mapping) -> None:
        """Write named (or 1-based record number) inputs into the swap array."""
        s = self.swap
        for k, v in inputs.items():
            if isinstance(k, (int, np.integer)):
                s[int(k) - 1] = v
            elif k in INPUTS:
                s[INPUTS[k] - 1] = v
            elif k in BLADE_INPUTS:
                v = np.asarray(v, float).reshape(-1)
                if v.size != self.n_blades:
                    raise ValueError(f"input {k!r} needs {self.n_blades} values, got {v.size}")
                for rec, x in zip(BLADE_INPUTS[k], v):
                    s[rec - 1] = x
            else:
                raise KeyError(f"unknown DISCON input {k!r}; valid: {sorted(INPUTS) + sorted(BLADE_INPUTS)}")

    def call_raw(self, status: int) -> None:
        """Call the controller with the swap array as it stands (record 1 set to ``status``).

        Raises DisconError on aviFAIL < 0 and RuntimeError if a first call (status 0) is needed."""
        self._check_open()
        if self._first and status != 0:
            raise RuntimeError("the first call after loading or reset must have status 0")
        if not self._first and status == 0:
            raise RuntimeError("status 0 (first call) again without reset(): ROSCO refuses to initialise twice")
        self.swap[R_STATUS - 1] = status
        self._fail.value = 0
        capture = self._first
        self._redirect(capture)
        try:
            self._fn(self._swap_p, ctypes.byref(self._fail), self._infile_b, self._outname_b, self._msg)
        finally:
            self._restore(capture)
        self._first = False
        self.calls += 1
        if self._fail.value < 0:
            self._first = True  # unusable state: insist on reset()
            raise DisconError(f"controller error (aviFAIL = {self._fail.value}, status {status}): "
                              f"{self.message or self.banner.strip()[-500:]}")

    @property
    def message(self) -> str:
        return self._msg.value.decode(errors="replace").strip()

    def call(self, status: int, inputs: Mapping | None = None) -> dict:
        """Set ``inputs`` (see :meth:`set_inputs`), call with ``status`` and return the demands:
        ``pitch`` (n_blades,) [rad] (records 42-44), ``pitch_collective`` [rad] (45), ``generator_torque``
        [N m HSS] (47), ``yaw_rate`` [rad/s] (48), ``shaft_brake`` (36), ``message`` and ``fail``."""
        if inputs:
            self.set_inputs(inputs)
        self.call_raw(status)
        s = self.swap
        return {"pitch": s[_PITCH_DEMANDS[:self.n_blades]].astype(float),
                "pitch_collective": float(s[R_PITCH_DEMAND - 1]),
                "generator_torque": float(s[R_GEN_TORQUE_DEMAND - 1]),
                "yaw_rate": float(s[R_YAW_RATE_DEMAND - 1]),
                "shaft_brake": float(s[R_SHAFT_BRAKE - 1]),
                "fail": int(self._fail.value), "message": self.message}

    # ---- file descriptor 1 ------------------------------------------------------------------
    def _redirect(self, capture: bool) -> None:
        if not self.quiet:
            return
        try:
            sys.stdout.flush()  # Python's own pending output goes to the real fd 1
        except (OSError, ValueError, AttributeError):
            pass
        self._fd_saved = os.dup(1)  # fd 1 itself may have been replaced since the last call (pytest capfd)
        if capture:
            fd = os.open(self._dir / "stdout.txt", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            os.dup2(fd, 1)
            os.close(fd)
        else:
            if self._fd_null < 0:
                self._fd_null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(self._fd_null, 1)

    def _restore(self, capture: bool) -> None:
        if not self.quiet:
            return
        os.dup2(self._fd_saved, 1)
        os.close(self._fd_saved)
        self._fd_saved = -1
        if capture:
            self.banner = (self._dir / "stdout.txt").read_text(errors="replace")
