"""Batched env logic shared by :class:`WindTurbineWakeEnv` (B = 1) and its vector env (B = num_envs).

It owns the simulator, the sensor layer (:mod:`.sensors`: every observation and every built-in controller
reads measured signals), the fault events and supervisory controller (:mod:`.faults`), the model error of
the simulated turbine (:mod:`.model_error`), the built-in FAST controllers and the per-turbine episode
bookkeeping, and turns the kernel outputs into observations, rewards and info, all with a leading batch
axis. The Gymnasium
classes only hold one of these and map the API.
"""
from __future__ import annotations

from operator import itemgetter
from typing import Any, Mapping

import numpy as np
from numba import njit

from .controller import FastPitchController, FastPitchParams, servodyn_torque
from .elastodyn import has_elastodyn
from .env_config import CONTROL_MODES, TORQUE_CONTROLS, EnvConfig, RewardWeights  # noqa: F401 (re-exported)
from .params import AZIMUTH, MEAN_WIND_SPEED, ParameterError
from .faults import STATE_NAMES, Supervisor
from .lidar import Lidar, LidarConfig
from .model_error import perturb
from .scenarios import Scenario, get_scenario
from .sensors import SensorLayer
from .simulator import OUTPUT_INDEX as O, NonFiniteStateError, SimConfig, Simulator
from .trim import trim
from .turbine import RPM, load_turbine
from .wind.realization import check_wind_file, realize


# Observation layout: (name, unit, offset, scale); obs = (value - offset) / scale, clipped to +-OBS_BOUND.
# Offsets/scales in SI; "rated" entries are filled from the turbine at construction.
OBS_BOUND = 10.0
_OBS_SPEC = (
    ("rotor_speed", "rad/s", "rated_speed", "0.1 rated_speed"),
    ("power", "W", "rated_power", "0.1 rated_power"),
    ("pitch1", "rad", 0.0, np.deg2rad(20.0)),
    ("pitch2", "rad", 0.0, np.deg2rad(20.0)),
    ("pitch3", "rad", 0.0, np.deg2rad(20.0)),
    ("flap_moment1", "N m", 0.0, 1.0e6),
    ("flap_moment2", "N m", 0.0, 1.0e6),
    ("flap_moment3", "N m", 0.0, 1.0e6),
    ("sin_azimuth", "-", 0.0, 1.0),
    ("cos_azimuth", "-", 0.0, 1.0),
    ("yaw_moment", "N m", 0.0, 5.0e5),
    ("tilt_moment", "N m", 0.0, 5.0e5),
    ("tower_acc", "m/s^2", 0.0, 1.0),
    ("hub_wind", "m/s", 0.0, 10.0),
    ("prev_action1", "-", 0.0, 1.0),
    ("prev_action2", "-", 0.0, 1.0),
    ("prev_action3", "-", 0.0, 1.0),
)
OBS_NAMES = tuple(s[0] for s in _OBS_SPEC)
LIDAR_SCALE = 10.0  # [m/s] scale of the optional lidar observations (offset 0)

# info entries: (info key, kernel output) for scalars, (info key, first of three blade outputs)
INFO_SCALARS = tuple((k, O[o]) for k, o in (
    ("time", "time"), ("azimuth", "azimuth"), ("rotor_speed", "rotor_speed"), ("generator_speed", "generator_speed"),
    ("generator_torque", "generator_torque"), ("power", "power"), ("tower_deflection", "tower_defl"),
    ("tower_acceleration", "tower_acc"), ("tip_clearance", "tip_clearance"), ("yaw_moment", "yaw_moment"),
    ("tilt_moment", "tilt_moment"), ("thrust", "thrust"), ("hub_wind", "hub_wind"), ("wake_y", "wake_y"),
    ("wake_z", "wake_z")))
INFO_BLADES = tuple((k, O[o]) for k, o in (
    ("pitch", "pitch1"), ("pitch_rate", "pitch_rate1"), ("blade_deflection", "blade_defl1"),
    ("root_flap_moment", "flap_moment1")))
#: the measured signals a policy may read, ``info["measured"][key]`` (same keys and units as the truth)
MEASURED_SCALARS = tuple((k, i) for k, i in INFO_SCALARS if k in (
    "time", "azimuth", "rotor_speed", "generator_speed", "generator_torque", "power", "tower_acceleration",
    "yaw_moment", "tilt_moment", "hub_wind"))
MEASURED_BLADES = tuple((k, i) for k, i in INFO_BLADES if k in ("pitch", "root_flap_moment"))
#: what a controller knows without a sensor: its own commands and the SCADA 10-min mean wind
MEASURED_KNOWN = ("pitch_demand", "power_setpoint", "mean_wind")
_NAMES = tuple(O)
_STATES = np.array(STATE_NAMES)
for _k, _i in INFO_BLADES:  # the three blade channels must be consecutive kernel outputs
    if [n[:-1] + "123"[j] for j, n in enumerate(_NAMES[_i:_i + 3])] != [_NAMES[_i][:-1] + c for c in "123"]:
        raise ImportError(f"kernel outputs of {_k!r} are not consecutive blades: {_NAMES[_i:_i + 3]}")


@njit(cache=True)
def _observe(out, cols, prev_action, offset, scale, i_az, k_sin, k_act, bound, obs):
    """obs = clip((raw - offset) / scale, +-bound), raw from the kernel outputs, sin/cos of the azimuth
    and the previous action; non-finite entries become 0."""
    for b in range(out.shape[0]):
        for k in range(cols.shape[0]):
            if cols[k] >= 0:
                v = out[b, cols[k]]
            elif k == k_sin:
                v = np.sin(out[b, i_az])
            elif k == k_sin + 1:
                v = np.cos(out[b, i_az])
            else:
                v = prev_action[b, k - k_act]
            x = (v - offset[k]) / scale[k]
            if not np.isfinite(x):
                x = 0.0
            obs[b, k] = min(max(x, -bound), bound)


@njit(cache=True)
def _reward(out, i_yaw, i_rate, i_power, power_set, c, terms):
    """Reward terms in rows 0-2 of ``terms`` (4, B): -(M_yaw/yaw_ref)^2, -w_rate mean_i (rate_i/rate_max)^2,
    -w_power shortfall; their sum in row 3 (added as numpy's ``sum(axis=0)`` adds: from +0.0, in row
    order); ``c`` = (yaw_ref, rate_max, w_rate, w_power, rated power)."""
    yaw_ref, rate_max, w_rate, w_power, rated = c[0], c[1], c[2], c[3], c[4]
    for b in range(out.shape[0]):
        y = out[b, i_yaw] / yaw_ref
        terms[0, b] = -(y * y)
        acc = 0.0
        for i in range(3):
            r = out[b, i_rate + i] / rate_max
            acc += r * r
        terms[1, b] = -w_rate * (acc / 3.0)
        terms[2, b] = -w_power * max(0.0, power_set[b] - out[b, i_power]) / rated
        terms[3, b] = ((0.0 + terms[0, b]) + terms[1, b]) + terms[2, b]


@njit(cache=True)
def _ipc_references(a, max_ipc, demand, pitch_ref, prev_action):
    """``ipc`` mode: pitch references (B, 3) = a_i max_ipc + the collective demand; the previous action
    (B, 3) = a_i (the first three entries of ``a``)."""
    for b in range(pitch_ref.shape[0]):
        for i in range(3):
            pitch_ref[b, i] = a[b, i] * max_ipc + demand[b]
            prev_action[b, i] = a[b, i]


@njit(cache=True)
def _beyond_limits(out, i_speed, speed_limit, i_clearance) -> bool:
    """True if any turbine's rotor speed exceeds ``speed_limit`` or its tip clearance is <= 0."""
    for b in range(out.shape[0]):
        if out[b, i_speed] > speed_limit or out[b, i_clearance] <= 0.0:
            return True
    return False


@njit(cache=True)
def _clip_actions(a, out) -> bool:
    """``out = clip(a, -1, 1)`` (B, n) if every entry of ``a`` is finite (then True); else False and
    ``out`` unchanged."""
    for b in range(a.shape[0]):
        for k in range(a.shape[1]):
            if not np.isfinite(a[b, k]):
                return False
    for b in range(a.shape[0]):
        for k in range(a.shape[1]):
            out[b, k] = min(max(a[b, k], -1.0), 1.0)
    return True


def _truncated_weibull(rng: np.random.Generator, a: float, k: float) -> float:
    """A Weibull(a, k) mean wind (eq. 4.2) conditioned on the operating range (inverse CDF of the truncated
    distribution: the turbine is parked outside it, which is not simulated)."""
    cdf = [1.0 - np.exp(-((v / a) ** k)) for v in (MEAN_WIND_SPEED.lo, MEAN_WIND_SPEED.hi)]
    if cdf[1] - cdf[0] < 1e-9:
        raise ParameterError(f"mean.weibull_a = {a} m/s, weibull_k = {k} put no probability in the operating "
                             f"range {MEAN_WIND_SPEED.range_text} m/s")
    u = rng.uniform(cdf[0], cdf[1])
    return float(a * (-np.log1p(-u)) ** (1.0 / k))


class TurbineBatch:
    """B turbines of one scenario, stepped together at the control rate.

    See :class:`wind_turbine_env.env.WindTurbineWakeEnv` for the meaning of every argument.
    """

    def __init__(self, batch: int, config: EnvConfig | None = None, **kwargs: Any):
        if config is None:
            config = EnvConfig(**kwargs)
        elif kwargs:
            config = config.replace(**kwargs)
        self.env_config = c = config
        self.scenario: Scenario = get_scenario(c.scenario, c.scenario_overrides)
        self.params = p = load_turbine(self.scenario.turbine)
        self.model_error = self.scenario.model_error
        self.true_params = perturb(p, self.model_error.draw(np.random.default_rng(0)))  # fixed error or none
        try:  # dt and aero_dt were checked on the modal structure; the turbine's default may be another
            self.config = c.sim_config or SimConfig.for_turbine(self.scenario.turbine, aero=c.aero, dt=c.dt,
                                                                aero_dt=c.aero_dt, structure=c.structure)
        except ValueError as e:
            raise ParameterError(str(e)) from None
        if self.config.structure == "modal" and not has_elastodyn(self.scenario.turbine):
            raise ParameterError(f"structure = 'modal' needs ElastoDyn data, which turbine "
                                 f"{self.scenario.turbine!r} has not; valid for it: ['hinge']")
        self.control_dt = self.config.control_dt
        self.control_mode, self.torque_control = c.control_mode, c.torque_control
        self.max_ipc = np.deg2rad(c.max_ipc_deg)
        self.episode_duration = c.episode_duration
        # a wind file must cover the rotor and last the episode: refused here, not at the first reset
        check_wind_file(self.scenario.wind, needed=self.episode_duration, rotor_radius=p.tip_radius,
                        hub_height=p.hub_height)
        self.weights = c.reward_weights
        rated_rpm = p.rated_rotor_speed / RPM
        lim = 1.3 * rated_rpm if c.overspeed_limit_rpm is None else c.overspeed_limit_rpm
        if not rated_rpm < lim <= 3 * rated_rpm:
            raise ParameterError(f"overspeed_limit_rpm = {lim:g} rpm is outside the allowed range "
                                 f"({rated_rpm:.3f}, {3 * rated_rpm:.3f}]")
        self.overspeed_limit = lim * RPM
        self.batch = batch
        self.n_action = 3 + (c.torque_control == "action")
        self.pitch_params = FastPitchParams.from_turbine(self.scenario.turbine)
        self.pitch_ctrl = FastPitchController(self.pitch_params, batch)
        self.sensors = SensorLayer(self.scenario.sensors, batch, self.control_dt, len(O),
                                   yaw_channel=self.config.yaw_channel)
        self.sensors.set_faults([(e.signal, e.type.split("_")[1], e.time, e.rate, e.value)
                                 for e in self.scenario.faults if e.type.startswith("sensor_")])
        self.supervisor = Supervisor(self.scenario.supervisor, self.scenario.faults, batch, p, self.control_dt,
                                     self.config.dt)
        self.meas = self.sensors.meas
        # the nacelle lidar (an option): line-of-sight speeds in info["measured"]["lidar_los"], and with
        # lidar_observations appended to the observation as (v_los - 0) / LIDAR_SCALE
        self.lidar = (Lidar(LidarConfig.from_spec(c.lidar), batch, self.control_dt, p.overhang * np.cos(p.shaft_tilt))
                      if c.lidar is not None else None)
        self.obs_names = OBS_NAMES
        if c.lidar_observations:
            lc = self.lidar.config
            self.obs_names = OBS_NAMES + tuple(f"lidar_los_b{j + 1}_g{g + 1}" for j in range(lc.n_beams)
                                               for g in range(lc.n_gates))
        # observation normalisation
        rated = {"rated_speed": p.rated_rotor_speed, "rated_power": p.rated_power}
        self.obs_offset = np.array([rated.get(o, o) if isinstance(o, str) else o for _, _, o, _ in _OBS_SPEC])
        self.obs_scale = np.array([0.1 * rated[s.split()[1]] if isinstance(s, str) else s for *_, s in _OBS_SPEC])
        self._obs_cols = np.array([O[n] if n in O else -1 for n in OBS_NAMES])
        # "yaw_moment" in the observation, reward and info is this structure's yaw load (YawBrMzp for the
        # modal model, the aerodynamic yaw_moment for the hinge model; layout.YAW_LOAD_CHANNEL)
        self.i_yaw = O[self.config.yaw_channel]
        # the single env's info scalars by one itemgetter over the output row (the yaw load of this structure)
        self._info_rows = tuple(
            (tuple(k for k, _ in sc), itemgetter(*(self.i_yaw if k == "yaw_moment" else i for k, i in sc)))
            for sc in (INFO_SCALARS, MEASURED_SCALARS))
        self._obs_cols[OBS_NAMES.index("yaw_moment")] = self.i_yaw
        self._trims: dict[tuple, Any] = {}
        self.sim: Simulator | None = None
        self.state = None
        # per-turbine episode data
        self.power_set = np.full(batch, p.rated_power)
        self.prev_action = np.zeros((batch, 3))
        self.pitch_ref = np.zeros((batch, 3))
        self.torque_ref = np.zeros(batch)
        self.out = np.zeros((batch, len(O)))
        self.mean_speed = np.zeros(batch)
        self.steps = np.zeros(batch, np.int64)
        self.end = np.full(batch, "", dtype=object)   # why each turbine's episode ended ("" = running)
        self._ended = False                            # any entry of ``end`` set by the last step
        self._no_end = np.zeros(batch, bool)          # the flags of a step in which no episode ended
        self._no_end.flags.writeable = False           # (shared by every such step: read-only)
        self.terminated = self._no_end
        # the step's constants, looked up once
        self._i = {k: O[k] for k in ("time", "rotor_speed", "generator_speed", "pitch1", "tip_clearance",
                                     "azimuth", "pitch_rate1", "power")}
        self._i_sin, self._i_act = OBS_NAMES.index("sin_azimuth"), OBS_NAMES.index("prev_action1")
        w = self.weights
        self._reward_coef = np.array([w.yaw_ref, p.pitch_rate_max, w.pitch_rate, w.power, p.rated_power])

    # ----------------------------------------------------------------------------------------- set-up
    def _trim(self, speed: float, shear: float | None):
        key = (round(speed, 9), shear, id(self.true_params))
        if key not in self._trims:
            self._trims[key] = trim(self.true_params, speed, config=self.config, shear=shear)
        return self._trims[key]

    def _episode_wind(self, rng: np.random.Generator, options: Mapping[str, Any] | None):
        sc = self.scenario
        if options:
            valid = ("scenario", "overrides", "wind_speed", "azimuth")
            bad = set(options) - set(valid)
            if bad:
                raise ParameterError(f"unknown reset option(s) {sorted(bad)}; valid: {list(valid)}")
            if "scenario" in options or "overrides" in options:
                sc = get_scenario(options.get("scenario", sc.mapping | {"name": sc.name}), options.get("overrides"))
                if sc.turbine != self.scenario.turbine:
                    raise ParameterError(f"reset option scenario uses turbine {sc.turbine!r}; this env was built for "
                                     f"{self.scenario.turbine!r}")
        if options and options.get("wind_speed") is not None:
            wc = sc.wind_at(MEAN_WIND_SPEED.check("reset option wind_speed", options["wind_speed"]))
        elif len(sc.mean_speeds) > 1:
            wc = sc.wind_at(sc.mean_speeds[int(rng.integers(len(sc.mean_speeds)))])
        elif sc.wind.mean.speed is None:
            wc = sc.wind_at(_truncated_weibull(rng, sc.wind.mean.weibull_a, sc.wind.mean.weibull_k))
        else:
            wc = sc.wind
        w = realize(wc, rng, duration=self.episode_duration + 2.0, rotor_radius=self.params.tip_radius,
                    hub_height=self.params.hub_height, needed=self.episode_duration)
        return w

    def reset(self, index: np.ndarray, rngs: list[np.random.Generator], options=None) -> None:
        """Start new episodes for the turbines in ``index`` (each with its own generator)."""
        p = self.params
        if options is not None and not isinstance(options, Mapping):
            raise ParameterError(f"reset options = {options!r} must be a dict")
        if (options or {}).get("azimuth") is not None:
            AZIMUTH.check("reset option azimuth", options["azimuth"])
        winds = [self._episode_wind(rng, options) for rng in rngs]
        if self.model_error.randomize and len(index) == self.batch:
            # domain randomisation: one draw per reset of the whole batch (the kernel shares one parameter
            # set), from a child generator so that the episode's own draws stay those of the nominal env
            self.true_params = perturb(p, self.model_error.draw(rngs[0].spawn(1)[0]))
            self._trims.clear()
            self.sim = None
        if self.sim is None:
            if len(index) != self.batch:
                raise RuntimeError("the first reset must reset every turbine")
            self.sim = Simulator(self.true_params, self.config, winds)
            self.state = self.sim.new_state(rotor_speed=p.rated_rotor_speed, pitch=p.pitch_min, gen_torque=0.0)
        else:
            for i, w in zip(index, winds):
                self.sim.set_wind(int(i), w)
        for i, w, rng in zip(index, winds, rngs):
            shear = w.shear_exponent if w.shear_code else None
            op = self._trim(w.mean_speed, shear)
            az = (options or {}).get("azimuth")
            az = float(rng.uniform(0.0, 2 * np.pi)) if az is None else float(az)
            one = self.sim.new_state(rotor_speed=op.rotor_speed, pitch=op.pitch, gen_torque=op.gen_torque,
                                     azimuth=az, blade_defl=op.blade_defl, tower_defl=op.tower_defl)
            self.state.set_row(i, one)
            self.power_set[i] = op.power
            self.mean_speed[i] = w.mean_speed
            self.pitch_ref[i] = op.pitch
            self.torque_ref[i] = op.gen_torque
            self.prev_action[i] = 0.0
            self.steps[i] = 0
        # First observation: the signals of one control period from a copy of the trimmed state with the
        # trim commands (the episode itself starts at the trimmed state, t = 0).
        probe = self.state.copy()
        out = self.sim.step(probe, self.pitch_ref, self.torque_ref)
        self.out[index] = out[index]
        self.out[index, O["time"]] = 0.0
        meas = self.sensors.reset(index, rngs, self.out)
        if self.lidar is not None:
            self.lidar.reset(index, rngs, self.sim, winds, self.out[:, O["time"]])
        self.scada_wind = self.sensors.scada_mean_wind(self.mean_speed)
        self.supervisor.reset(index, self.pitch_ref[index], self.torque_ref[index])
        # the built-in controller starts bumpless from these first measurements (as an external one would)
        pit = meas[index][:, [O["pitch1"], O["pitch2"], O["pitch3"]]].mean(1)
        self.pitch_ctrl.reset(pit, meas[index, O["rotor_speed"]], index=index)

    # ------------------------------------------------------------------------------------------- step
    def commands(self, action: np.ndarray) -> None:
        """Pitch and torque references for the coming period from ``action`` (B, n_action) in [-1, 1]."""
        p = self.params
        a = action
        if self.control_mode == "ipc":
            _ipc_references(a, self.max_ipc, self.pitch_ctrl.demand, self.pitch_ref, self.prev_action)
        else:
            self.pitch_ref[:] = p.pitch_min + 0.5 * (a[:, :3] + 1.0) * (p.pitch_max - p.pitch_min)
            self.prev_action[:] = a[:, :3]
        if self.torque_control == "law":
            servodyn_torque(self.meas[:, self._i["generator_speed"]], p, out=self.torque_ref)
        else:
            self.torque_ref[:] = 0.5 * (a[:, 3] + 1.0) * p.generator_torque_max

    def advance(self) -> np.ndarray:
        """One control period; returns the terminated flags (B,), the reasons in ``self.end``. In a step in
        which no episode ended the flags are one shared read-only array: copy them to keep or change them."""
        if self._ended:
            self.end[:] = ""
        ended = False
        ix = self._i
        sup = self.supervisor
        sup.apply(self.pitch_ref, self.torque_ref, self.state.pitch)
        try:
            out = self.sim.step(self.state, sup.pitch_act, sup.torque_act)
            np.copyto(self.out, out)
        except NonFiniteStateError as e:  # rare: find every bad turbine, keep the others' outputs
            ended = True
            self.out[:] = self.sim.outputs
            for i in np.flatnonzero(self.sim.status):
                self.end[i] = f"non-finite state ({e})" if len(self.end) == 1 else f"non-finite state in turbine {i}"
            self.out[~np.isfinite(self.out)] = 0.0
        self.steps += 1
        meas = self.sensors.measure(self.out)
        if self.lidar is not None:
            self.lidar.measure(self.sim, self.out[:, ix["time"]], self.steps)
        i_om, i_p = ix["rotor_speed"], ix["pitch1"]
        sup.check(self.out[:, ix["time"]], meas[:, i_om], meas[:, i_p:i_p + 3])
        if _beyond_limits(self.out, i_om, self.overspeed_limit, ix["tip_clearance"]):  # rare
            ended = True
            om = self.out[:, i_om]
            for i in np.flatnonzero(om > self.overspeed_limit):
                if not self.end[i]:
                    self.end[i] = (f"rotor overspeed: {om[i] / RPM:.2f} rpm above the limit "
                                   f"{self.overspeed_limit / RPM:.2f} rpm")
            clr = self.out[:, ix["tip_clearance"]]
            for i in np.flatnonzero(clr <= 0.0):
                if not self.end[i]:
                    self.end[i] = f"tower strike: tip-tower clearance {clr[i]:.3f} m <= 0"
        if self.control_mode == "ipc":
            self.pitch_ctrl.update_measured(meas, i_om, i_p)
        self._ended = ended
        self.terminated = self.end != "" if ended else self._no_end
        return self.terminated

    def observation(self) -> np.ndarray:
        """Normalised observations (B, n_obs) float32, clipped to +-OBS_BOUND (documented)."""
        obs = np.empty((self.batch, len(self.obs_names)), np.float32)
        n = len(OBS_NAMES)
        _observe(self.meas, self._obs_cols, self.prev_action, self.obs_offset, self.obs_scale, self._i["azimuth"],
                 self._i_sin, self._i_act, OBS_BOUND, obs[:, :n])
        if n < obs.shape[1]:
            np.clip(self.lidar.los.reshape(self.batch, -1) / LIDAR_SCALE, -OBS_BOUND, OBS_BOUND, out=obs[:, n:],
                    casting="unsafe")
        return obs

    def reward(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The rewards (B,) and their terms, each (B,): views of one new array per call (the vector env
        returns them as they are)."""
        terms = np.empty((4, self.batch))
        _reward(self.out, self.i_yaw, self._i["pitch_rate1"], self._i["power"], self.power_set, self._reward_coef,
                terms)
        return terms[3], {"yaw": terms[0], "pitch_rate": terms[1], "power": terms[2]}

    def info(self) -> dict[str, np.ndarray]:
        """Physical signals of the step (SI), batched: scalars (B,), per-blade entries (B, 3)."""
        o = self.out
        info = {k: o[:, i].copy() for k, i in INFO_SCALARS}
        info["yaw_moment"] = o[:, self.i_yaw].copy()
        for k, i in INFO_BLADES:
            info[k] = o[:, i:i + 3].copy()
        info["pitch_demand"] = self.pitch_ref.copy()
        info["power_setpoint"] = self.power_set.copy()
        info["mean_wind"] = self.mean_speed.copy()
        m = self.meas
        meas = {k: m[:, i].copy() for k, i in MEASURED_SCALARS}
        meas["yaw_moment"] = m[:, self.i_yaw].copy()  # the yaw sensor reads the structure's yaw load
        for k, i in MEASURED_BLADES:
            meas[k] = m[:, i:i + 3].copy()
        meas.update(pitch_demand=info["pitch_demand"], power_setpoint=info["power_setpoint"],
                    mean_wind=self.scada_wind.copy())
        if self.lidar is not None:
            meas["lidar_los"] = self.lidar.los.copy()
        info["measured"] = meas
        self._supervisor_info(info, slice(None))
        return info

    def info_single(self, b: int = 0) -> dict:
        """The same for one turbine as Python floats and (3,) arrays (the single env's ``info``)."""
        (keys, get), (mkeys, mget) = self._info_rows
        row = self.out[b]
        info = dict(zip(keys, get(row.tolist())))  # Python floats, as float(row[i])
        for k, i in INFO_BLADES:
            info[k] = row[i:i + 3].copy()
        info["pitch_demand"] = self.pitch_ref[b].copy()
        info["power_setpoint"] = float(self.power_set[b])
        info["mean_wind"] = float(self.mean_speed[b])
        mrow = self.meas[b]
        meas = dict(zip(mkeys, mget(mrow.tolist())))
        for k, i in MEASURED_BLADES:
            meas[k] = mrow[i:i + 3].copy()
        meas.update(pitch_demand=info["pitch_demand"], power_setpoint=info["power_setpoint"],
                    mean_wind=float(self.scada_wind[b]))
        if self.lidar is not None:
            meas["lidar_los"] = self.lidar.los[b].copy()
        info["measured"] = meas
        self._supervisor_info(info, b)
        return info

    def _supervisor_info(self, info: dict, b) -> None:
        """Supervisor entries: state ("running", "shutting down", "stopped"), reason, trip and stop times
        [s] (inf before), grid connected, and the pitch references the actuators received."""
        s = self.supervisor
        if isinstance(b, slice):
            info["supervisor"] = _STATES[s.state]
            info["shutdown_reason"] = s.reason.astype(str)
            info["shutdown_time"] = s.t_trip.copy()
            info["stop_time"] = s.t_stop.copy()
            info["grid_connected"] = s.grid.copy()
            info["pitch_command"] = s.pitch_act.copy()
        else:
            info["supervisor"] = STATE_NAMES[s.state[b]]
            info["shutdown_reason"] = str(s.reason[b])
            info["shutdown_time"] = float(s.t_trip[b])
            info["stop_time"] = float(s.t_stop[b])
            info["grid_connected"] = bool(s.grid[b])
            info["pitch_command"] = s.pitch_act[b].copy()

    # ------------------------------------------------------------------------------- action helpers
    def pitch_to_action(self, pitch) -> np.ndarray:
        """Absolute pitch [rad] -> action in ``full`` mode (inverse of the affine map)."""
        p = self.params
        return np.asarray(2.0 * (np.asarray(pitch) - p.pitch_min) / (p.pitch_max - p.pitch_min) - 1.0, np.float32)

    def torque_to_action(self, torque) -> np.ndarray:
        """Generator torque [N m HSS] -> action entry (torque_control = "action")."""
        return np.asarray(2.0 * np.asarray(torque) / self.params.generator_torque_max - 1.0, np.float32)

    def offset_to_action(self, offset) -> np.ndarray:
        """Individual pitch offset [rad] -> action in ``ipc`` mode."""
        return np.asarray(np.asarray(offset) / self.max_ipc, np.float32)
