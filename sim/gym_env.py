"""``tasnsc/PedestrianCrossing-v0``: an ego vehicle turns through a signalised corner with walkers.

One step is 0.1 s of SUMO. The ego (vehicle ``ego``) arrives on arm 0 and turns right onto
arm 1 (or goes straight with ``ego_route="straight"``), over the crosswalk whose walkers have
the walk signal while the ego's road has green. SUMO starts in ``reset``, never in
``__init__``. The simulation is a :class:`sim.world.World`, the same one the scene recorder
steps: same scenario and scene seed -> the same walkers, intent cue and signal plan as a
recorded scene (``info["scene_seed"]`` is the seed the episode's walkers were drawn from).

Observation: bounded float32 Box, laid out by :class:`sim.env_layout.ObservationLayout` (ego
state; ``max_peds`` pedestrian slots, nearest first, padded with mask 0: relative position,
velocity, ``n_paths`` predicted paths of ``path_points`` points relative to the ego and their
weights; the walk state of the four crosswalks). ``env.unwrapped.layout.unpack(obs)`` names
the blocks.

Action: Box(-1, 1, (1,)): longitudinal acceleration, -1 = -6 m/s^2 (full braking), 0 = none,
+1 = +3 m/s^2 (:func:`sim.env_layout.action_to_accel`; ``accel_to_action`` for the inverse).

Reward per step (weights are the module's ``*_REWARD`` / ``*_PENALTY`` constants):
``0.1 * progress (m)``; ``-100`` on a collision; ``-1`` while any pedestrian is closer than
``near_miss_m`` to the ego footprint; ``-0.05 * (|a| - 3)`` for braking harder than 3 m/s^2.

Termination: the ego is 15 m (``EXIT_CLEAR_M``) along its exit edge, or it left the network,
or it hit a pedestrian. Truncation: ``time_limit_s``.

``info``: ``prediction_latency_s`` (this step; wall time, so leave it out with
``timing_in_info=False`` where info must be bit-for-bit reproducible, as in gymnasium's
determinism check), ``min_distance_m`` (ego footprint to the nearest pedestrian), ``collisions``
(this episode: the moving ego's footprint, faster than ``tasnsc.data.motion.MOVING_SPEED``,
touching a walker, or SUMO's own pedestrian collisions), ``contacts_while_stopped`` (walkers who
walked into the stopped ego; SUMO's walkers do not avoid it), ``prediction_ade_m`` /
``prediction_fde_m`` (best path of predictions whose 5 s horizon ended this step, against what
the walkers did; None when none ended), ``n_pedestrians``, ``sim_time_s``, ``scene_seed``, and
after a step ``cleared`` and ``on_crosswalk`` (the ego's footprint overlaps its crosswalk).

``render_mode="rgb_array"``: the junction, walkers, ego and predicted paths, ``(480, 480, 3)`` uint8.
The ego's speed mode is 0 (SUMO would make it yield): the planner decides, collisions are geometric.

Guarantees: an action that is not one finite number (shape ``(1,)``) raises
:class:`InvalidAction` and leaves the episode as it was; libsumo runs one simulation per
process (one :class:`sim.session.SumoSession`), so a second environment's ``reset`` in the same
process raises :class:`sim.session.SumoBusyError` while the first is open (run many as
``gymnasium.vector.AsyncVectorEnv``, one subprocess each); ``step`` before ``reset``, after
``close`` or after the episode terminated or was truncated raises ``gymnasium.error.ResetNeeded``
(gymnasium's error for a call that needs a ``reset`` first); construction values out of range
(:data:`SETTINGS`, e.g. ``time_limit_s=-1``) raise ValueError naming them; the temporary network folder is removed on
``close``, on a failed ``reset``, when the environment is garbage-collected, and (if the process
was killed) by the next environment's first ``reset``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import weakref
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scenarios.spec import load_spec
from tasnsc.data.motion import MOVING_SPEED
from tasnsc.data.scene import walk_value
from tasnsc.evaluation.protocol import ProtocolConfig
from tasnsc.predictors.baselines import ConstantVelocity

from .ego import EGO_LENGTH, EGO_WIDTH, convex_overlap, footprint, footprint_distance
from .env_layout import EGO_SIZE, MAX_EGO_SPEED_MS, InvalidAction, ObservationLayout, check_action  # noqa: F401
from .env_predict import PredictionLog, WalkerHistory, load_predictor
from .env_setup import HORIZON_STEPS, SETTINGS, WORK_PREFIX, _check_settings, _sweep_env_folders  # noqa: F401 (re-exported)
from .network import build
from .session import SumoSession
from .world import DT, World

ROUTES = {"right": ("in0", "out1"), "straight": ("in0", "out2"), "left": ("in0", "out3")}
SCENE_SEEDS = 100_000  # an episode's walkers come from a scene seed in 0..SCENE_SEEDS-1

OBS_S = ProtocolConfig().obs_s  # s of history a predictor observes (the evaluation protocol's window)
HORIZON_S = ProtocolConfig().fut_s  # s predicted, and scored against what the walkers did
OBS_STEPS = int(round(OBS_S / DT)) + 1  # samples in an observed window, both ends included
VELOCITY_WINDOW_S = ConstantVelocity().window_s  # s over which a walker's observed velocity is taken
HISTORY_STEPS = OBS_STEPS + HORIZON_STEPS + 10  # positions kept per walker: a window, a horizon, slack
EGO_REACH = float(np.hypot(EGO_LENGTH / 2, EGO_WIDTH / 2)) + 1e-6  # m, the footprint's enclosing circle
EXIT_CLEAR_M = 15.0  # m along the exit edge at which the ego has cleared the junction

PROGRESS_REWARD_PER_M = 0.1
COLLISION_PENALTY = 100.0
NEAR_MISS_PENALTY = 1.0  # per step with a walker closer than near_miss_m
HARD_BRAKE_MS2 = 3.0  # braking harder than this costs HARD_BRAKE_PENALTY per m/s^2 beyond it
HARD_BRAKE_PENALTY = 0.05


class PedestrianCrossingEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / DT))}

    def __init__(self, scenario: str = "orthogonal", predictor=None, *, max_peds: int = 20, n_paths: int = 3,
                 path_points: int = 5, ego_route: str = "right", time_limit_s: float = 40.0,
                 near_miss_m: float = 1.5, peds_per_hour: float = 3000.0, warmup_s: float = 40.0,
                 ego_speed: float = 8.0, visible_m: float = 40.0, timing_in_info: bool = True,
                 render_mode: str | None = None):
        if ego_route not in ROUTES:
            raise ValueError(f"ego_route: expected one of {sorted(ROUTES)}, got {ego_route!r}")
        _check_settings(max_peds=max_peds, n_paths=n_paths, path_points=path_points, time_limit_s=time_limit_s,
                        near_miss_m=near_miss_m, peds_per_hour=peds_per_hour, warmup_s=warmup_s,
                        ego_speed=ego_speed, visible_m=visible_m)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        base = load_spec(scenario)
        self.scenario = base.with_overrides(demand=replace(base.demand, peds_per_hour=peds_per_hour),
                                            duration_s=warmup_s + time_limit_s + 30.0)
        self.predictor_arg = predictor
        self.max_peds, self.n_paths, self.path_points = max_peds, n_paths, path_points
        self.ego_route, self.time_limit_s, self.near_miss_m = ego_route, time_limit_s, near_miss_m
        self.warmup_s, self.ego_speed, self.visible_m = warmup_s, ego_speed, visible_m
        self.timing_in_info = timing_in_info
        self.render_mode = render_mode
        self.layout = ObservationLayout(max_peds, n_paths, path_points)
        self.obs_size = self.layout.size
        self._obs_low, self._obs_high = self.layout.bounds(self.scenario.arm_length)
        self.observation_space = spaces.Box(self._obs_low, self._obs_high, dtype=np.float32)
        self.action_space = spaces.Box(np.float32(-1.0), np.float32(1.0), shape=(1,), dtype=np.float32)
        self._exit = ROUTES[ego_route][1]
        self._cross_arm = int(self._exit[3:])  # the crosswalk over the exit arm
        self._work: Path | None = None
        self._net = None
        self._session: SumoSession | None = None
        self._world: World | None = None
        self._cleanup = None
        self._hist = WalkerHistory(HISTORY_STEPS)  # each walker's last positions
        self._log: PredictionLog | None = None
        self._drawn_paths: list[np.ndarray] = []  # world-frame predicted paths (k, H, 2) of the last step, for render()
        self._vel_n = int(round(VELOCITY_WINDOW_S / DT)) + 1  # samples spanning the velocity window
        self._speed = ego_speed
        self._elapsed = 0.0
        self._collisions = 0
        self._contacts = 0
        self._ended = False  # the episode terminated or was truncated: step() needs a reset() first

    # -- setup ---------------------------------------------------------------------------------
    def _ensure_network(self):
        if self._net is None:
            if self._work is None:
                _sweep_env_folders()
                self._work = Path(tempfile.mkdtemp(prefix=f"{WORK_PREFIX}{os.getpid()}-"))
                self._cleanup = weakref.finalize(self, shutil.rmtree, str(self._work), ignore_errors=True)
            self._net = build(self.scenario, self._work / "net")
            self._log = PredictionLog(load_predictor(self.predictor_arg), self._net, OBS_STEPS, HORIZON_S)

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        try:
            return self._reset()
        except BaseException:
            self.close()  # a failed reset leaves no simulation and no temporary folder
            raise

    def _reset(self):
        self._ensure_network()
        scene_seed = int(self.np_random.integers(0, SCENE_SEEDS))
        self._world = world = World(self.scenario.with_overrides(seed=scene_seed), self._net, self._work)
        if self._session is None:
            self._session = SumoSession(world.sumo_args(), holder=type(self).__name__)
        self._session.restart(world.sumo_args())  # starts it on the first reset; refused while another is open
        world.attach(self._session)
        ls = self._session.ls
        self._hist, self._drawn_paths = WalkerHistory(HISTORY_STEPS), []
        self._log.pending.clear()
        for _ in range(int(round(self.warmup_s / DT))):
            self._advance()
        frm, to = ROUTES[self.ego_route]
        ls.route.add("ego_route", [frm, to])
        ls.vehicle.add("ego", "ego_route", typeID="car", departLane="best", departPos="5",
                       departSpeed=str(self.ego_speed))
        ls.vehicle.setSpeedMode("ego", 0)  # ignore right of way, lights and foes: the planner decides
        ls.vehicle.setLaneChangeMode("ego", 0)
        ls.vehicle.setColor("ego", (255, 0, 0, 255))
        self._advance()
        self._speed = self.ego_speed
        self._elapsed = 0.0
        self._collisions = 0
        self._contacts = 0
        self._ended = False
        return self._observe()

    def _reward(self, progress_m: float, collided: bool, min_distance_m: float, accel_ms2: float) -> float:
        """One step's reward; see the module docstring."""
        reward = PROGRESS_REWARD_PER_M * progress_m
        if collided:
            reward -= COLLISION_PENALTY
        if min_distance_m < self.near_miss_m:
            reward -= NEAR_MISS_PENALTY
        if accel_ms2 < -HARD_BRAKE_MS2:
            reward -= HARD_BRAKE_PENALTY * (abs(accel_ms2) - HARD_BRAKE_MS2)
        return float(reward)

    def _episode_end(self, cleared: bool, collided: bool, elapsed_s: float) -> tuple[bool, bool]:
        """(terminated, truncated): terminated when the ego cleared the junction or hit a walker,
        else truncated once ``time_limit_s`` has passed (to float rounding of the 0.1 s steps)."""
        terminated = bool(cleared or collided)
        return terminated, bool(not terminated and elapsed_s >= self.time_limit_s - 1e-9)

    def step(self, action):
        if self._session is None or not self._session.is_open:
            raise gym.error.ResetNeeded("step() called before reset() or after close(); call reset() first")
        if self._ended:
            raise gym.error.ResetNeeded("step() called after the episode ended (terminated or truncated); call "
                                        "reset() to start a new one")
        a = check_action(action)
        ls = self._session.ls
        self._speed = float(np.clip(self._speed + a * DT, 0.0, MAX_EGO_SPEED_MS))
        ls.vehicle.setSpeed("ego", self._speed)
        before = ls.vehicle.getDistance("ego")
        self._advance()
        self._elapsed += DT
        ego_alive = "ego" in ls.vehicle.getIDList()
        progress = (ls.vehicle.getDistance("ego") - before) if ego_alive else 0.0
        obs, info = self._observe(ego_alive)
        collided = info["collision_this_step"]
        reward = self._reward(progress, collided, info["min_distance_m"], a)
        cleared = (not ego_alive) or (ls.vehicle.getRoadID("ego") == self._exit
                                      and ls.vehicle.getLanePosition("ego") > EXIT_CLEAR_M)
        terminated, truncated = self._episode_end(cleared, collided, self._elapsed)
        self._ended = terminated or truncated
        info["cleared"] = bool(cleared)
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            return None
        if self._net is None or self._session is None or not self._session.is_open:
            raise gym.error.ResetNeeded("render() called before reset() or after close(); call reset() first")
        from .render import draw_frame

        st = self._ego_state()
        walkers = self._hist.last() if len(self._hist) else None
        paths = [p for block in self._drawn_paths for p in block]
        return draw_frame(self._net, ego_xy=None if st is None else st[0], heading=None if st is None else st[1],
                          walkers=walkers, paths=paths,
                          extent_m=self.scenario.arm_length)

    def close(self):
        if self._session is not None:
            self._session.close()
            self._session = None
        self._world = None
        self._log = None
        if self._work is not None:
            shutil.rmtree(self._work, ignore_errors=True)
            if self._cleanup is not None:
                self._cleanup.detach()
            self._work = None
            self._net = None

    # -- internals -----------------------------------------------------------------------------
    @property
    def _t(self) -> float:
        return self._world.t

    def _advance(self):
        world = self._world
        world.step()
        self._hist.append(world.ids, world.positions)

    def _ego_state(self, alive: bool | None = None):
        """The ego's front bumper position and unit heading, or None when it has left (``alive``:
        whether it is still in the simulation, if already known this step)."""
        ls = self._session.ls
        if not (("ego" in ls.vehicle.getIDList()) if alive is None else alive):
            return None
        x, y = ls.vehicle.getPosition("ego")  # front bumper
        ang = np.radians(90.0 - ls.vehicle.getAngle("ego"))  # SUMO: degrees clockwise from north
        return np.array([x, y]), np.array([np.cos(ang), np.sin(ang)])

    def _observe(self, ego_alive: bool | None = None):
        ls = self._session.ls
        lay = self.layout
        obs = np.zeros(lay.size, dtype=np.float32)
        info = {"prediction_latency_s": 0.0, "min_distance_m": float("inf"), "collision_this_step": False,
                "prediction_ade_m": None, "prediction_fde_m": None, "sim_time_s": self._t,
                "n_pedestrians": 0, "scene_seed": self._world.spec.seed, "on_crosswalk": False}
        signals = self._world.signals
        sig = [walk_value(signals.get(f"ped_{x.id}", "red")) for x in self._net.crossings][:4]
        obs[lay.signals] = np.asarray(sig + [0.0] * (4 - len(sig)), np.float32)
        self._log.score(self._hist, self._t, info)
        self._drawn_paths = []
        st = self._ego_state(ego_alive)
        if st is not None:
            self._observe_ego(obs, info, *st, ls.vehicle.getSpeed("ego"))
        info["collisions"] = self._collisions
        info["contacts_while_stopped"] = self._contacts
        if not self.timing_in_info:
            del info["prediction_latency_s"]
        np.clip(obs, self._obs_low, self._obs_high, out=obs)
        return obs, info

    def _observe_ego(self, obs: np.ndarray, info: dict, ego: np.ndarray, heading: np.ndarray, speed: float):
        lay = self.layout
        cross, centre, polygon, hub, reach = self._ego_crossing()
        dist_cross = float(np.linalg.norm(centre - ego)) if cross else 0.0
        obs[:6] = [ego[0], ego[1], speed, heading[0], heading[1], dist_cross]
        if polygon is not None:
            mid = ego - heading * (EGO_LENGTH / 2)  # the footprint's centre
            # the footprint's and the crosswalk's enclosing circles apart: no overlap, without the full test
            apart = np.hypot(*(mid - hub)) > reach + EGO_REACH
            info["on_crosswalk"] = False if apart else convex_overlap(footprint(ego, heading), polygon)
        hist = self._hist
        if not len(hist):
            return
        slots = hist.slots()
        pos = hist.last(slots)
        d_all = footprint_distance(ego, heading, pos)
        info["min_distance_m"] = float(d_all.min())
        sumo_hits = [c for c in self._session.ls.simulation.getCollisions() if "ego" in (c.collider, c.victim)
                     and "pedestrian" in (c.colliderType, c.victimType)]
        if (d_all <= 0.0).any() or sumo_hits:
            if speed > MOVING_SPEED:  # the ego drove into a walker
                self._collisions += 1
                info["collision_this_step"] = True
            else:  # a walker walked into the stopped ego (SUMO walkers do not avoid it)
                self._contacts += 1
        order = np.argsort(d_all)
        near = np.hypot(*(pos - ego).T) <= self.visible_m
        order = order[near[order]][:self.max_peds]
        S = len(order)
        info["n_pedestrians"] = S
        if not S:
            return
        keys = list(hist)
        sel = [keys[i] for i in order.tolist()]
        preds = self._log.predict(hist, sel, self._world.signals, self._t, info)
        # the walkers' slots, nearest first: mask, position relative to the ego, velocity over the window
        mine = slots[order]
        last = pos[order]
        m = np.minimum(hist.lengths(mine), self._vel_n)
        v = (last - hist.back(mine, m)) / (np.maximum(1, m - 1) * DT)[:, None]
        peds = obs[EGO_SIZE:EGO_SIZE + S * lay.per_ped].reshape(S, lay.per_ped)
        peds[:, 0] = 1.0
        peds[:, 1:3] = last - ego
        peds[:, 3:5] = v
        if preds is None:
            return
        self._observe_paths(peds, preds, ego)

    def _observe_paths(self, peds: np.ndarray, preds: list, ego: np.ndarray) -> None:
        """Each selected walker's ``n_paths`` heaviest predicted paths (every ``stride`` steps, relative
        to the ego) and their weights, into its slot of ``peds`` ``(S, per_ped)`` (a view of the observation)."""
        K, PP = self.n_paths, self.path_points
        stride = max(1, int(round(HORIZON_STEPS / PP)))
        end = 5 + K * PP * 2
        tops = [np.argsort(-p.weights)[:K] for p in preds]  # (per walker: the order of its own sort)
        paths = [p.paths for p in preds]
        if len({a.shape[1:] for a in paths}) != 1:  # paths of unequal lengths: walker by walker
            for k, (p, top) in enumerate(zip(preds, tops)):
                chosen = p.paths[top]
                self._drawn_paths.append(chosen)
                pts = chosen[:, stride - 1::stride][:, :PP]
                np.reshape(peds[k, 5:end], (K, PP, 2), copy=False)[:len(top), :pts.shape[1]] = pts - ego
                peds[k, end:end + len(top)] = p.weights[top]
            return
        sizes = np.fromiter((len(t) for t in tops), np.int64, len(tops))
        firsts = np.cumsum(sizes) - sizes
        offsets = np.cumsum([0] + [len(a) for a in paths[:-1]])
        rows = np.concatenate(tops) + np.repeat(offsets, sizes)  # the chosen paths among all walkers' paths
        chosen = np.concatenate(paths)[rows]
        self._drawn_paths.append(chosen)
        walker = np.repeat(np.arange(len(tops)), sizes)
        rank = np.arange(len(rows)) - np.repeat(firsts, sizes)
        pts = chosen[:, stride - 1::stride][:, :PP]
        blocks = np.reshape(peds[:, 5:end], (len(peds), K, PP, 2), copy=False)
        blocks[walker, rank, :pts.shape[1]] = pts - ego
        peds[walker, end + rank] = np.concatenate([p.weights for p in preds])[rows]

    def _crossing_for_ego(self):
        for x in self._net.crossings:
            if self._net.crossing_arm.get(x.id) == self._cross_arm:
                return x
        return None

    def _ego_crossing(self):
        """The crossing the ego crosses, its centre, its polygon (or None) and the polygon's
        enclosing circle (centre, radius), kept per network."""
        net = self._net
        if getattr(self, "_ego_crossing_of", None) is not net:
            cross = self._crossing_for_ego()
            centre = np.asarray(cross.centreline).mean(axis=0) if cross else None
            polygon = np.asarray(cross.polygon, float) if cross is not None and cross.polygon is not None else None
            hub = reach = None
            if polygon is not None:
                hub = polygon.mean(axis=0)
                reach = float(np.hypot(*(polygon - hub).T).max()) + 1e-6
            self._ego_crossing_cache, self._ego_crossing_of = (cross, centre, polygon, hub, reach), net
        return self._ego_crossing_cache
