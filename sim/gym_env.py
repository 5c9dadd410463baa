"""``tasnsc/PedestrianCrossing-v0``: an ego vehicle turns through a signalised corner with walkers.

One step is 0.1 s of SUMO. The ego (vehicle ``ego``) arrives on arm 0 and turns right onto
arm 1 (or goes straight with ``ego_route="straight"``), over the crosswalk whose walkers have
the walk signal while the ego's road has green. SUMO starts in ``reset``, never in
``__init__``.

Observation (float32, fixed size):
    ego: x, y (m, world), speed (m/s), cos/sin heading, distance to the crosswalk it crosses (m)
    per pedestrian slot (``max_peds``, nearest first; padded, ``mask`` 0 for empty slots):
        mask, x - ego x, y - ego y, vx, vy
        predicted paths: ``n_paths`` x ``path_points`` x (dx, dy) relative to the ego
        path weights: ``n_paths``
    pedestrian signals: walk state of the four crosswalks (1 walk, 0.5 flashing, 0 don't walk)

Action: longitudinal acceleration (m/s^2), Box(-6, 3).

Reward per step: ``0.1 * progress (m)``; ``-100`` on a collision; ``-1`` while any pedestrian
is closer than ``near_miss_m`` to the ego footprint; ``-0.05 * (|a| - 3)`` for braking harder
than 3 m/s^2.

Termination: the ego is 15 m past the junction on its exit edge, or it hit a pedestrian.
Truncation: ``time_limit_s``.

``info``: ``prediction_latency_s`` (this step; wall time, so leave it out with
``timing_in_info=False`` where info must be bit-for-bit reproducible, as in gymnasium's
determinism check), ``min_distance_m`` (ego footprint to the nearest pedestrian), ``collisions``
(this episode: the moving ego's footprint, faster than 0.5 m/s, touching a walker, or SUMO's own
pedestrian collisions), ``contacts_while_stopped`` (walkers who walked into the stopped ego;
SUMO's walkers do not avoid it), ``prediction_ade_m`` / ``prediction_fde_m`` (best path of
predictions whose 5 s horizon ended this step, against what the walkers did; None when none
ended), ``n_pedestrians``, ``sim_time_s``.

SUMO's own junction logic would make the ego yield to walkers: the ego's speed mode is 0, so
what happens is down to the planner, and collisions are measured geometrically.

Guarantees: an action that is not one finite number (shape ``(1,)``) raises
:class:`InvalidAction` and leaves the episode as it was; libsumo runs one simulation per
process, so a second environment's ``reset`` in the same process raises
:class:`sim.simulate.SumoBusyError` while the first is open (run many as
``gymnasium.vector.AsyncVectorEnv``, one subprocess each); ``step`` before ``reset`` or after
``close`` raises ``gymnasium.error.ResetNeeded``; the temporary network folder is removed on
``close``, on a failed ``reset``, when the environment is garbage-collected, and (if the process
was killed) by the next environment's first ``reset``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import weakref
from collections import deque
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from scenarios.spec import load_spec
from tasnsc.scene import WALK_VALUE

from . import simulate as simmod
from .network import build

EGO_LENGTH, EGO_WIDTH, PED_RADIUS = 4.5, 1.8, 0.3
MOVING_MS = 0.5  # an ego slower than this does not hit anyone: walkers walked into it
ROUTES = {"right": ("in0", "out1"), "straight": ("in0", "out2"), "left": ("in0", "out3")}
WORK_PREFIX = "tasnsc-env-"


class InvalidAction(gym.error.InvalidAction, ValueError):
    """An action that is not one finite acceleration."""


def _sweep_env_folders() -> None:
    """Remove ``tasnsc-env-PID-*`` temporary folders whose process is gone (a killed run's)."""
    from tasnsc.scene import _pid_alive

    tmp = Path(tempfile.gettempdir())
    for p in tmp.glob(f"{WORK_PREFIX}*-*"):
        pid = p.name[len(WORK_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and p.is_dir() and not p.is_symlink() and not _pid_alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


class PedestrianCrossingEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, scenario: str = "orthogonal", predictor=None, *, max_peds: int = 20, n_paths: int = 3,
                 path_points: int = 5, ego_route: str = "right", time_limit_s: float = 40.0,
                 near_miss_m: float = 1.5, peds_per_hour: float = 3000.0, warmup_s: float = 40.0,
                 ego_speed: float = 8.0, visible_m: float = 40.0, timing_in_info: bool = True):
        if ego_route not in ROUTES:
            raise ValueError(f"ego_route: expected one of {sorted(ROUTES)}, got {ego_route!r}")
        base = load_spec(scenario)
        self.scenario = base.with_overrides(demand=replace(base.demand, peds_per_hour=peds_per_hour),
                                        duration_s=warmup_s + time_limit_s + 30.0)
        self.predictor_arg = predictor
        self.max_peds, self.n_paths, self.path_points = max_peds, n_paths, path_points
        self.ego_route, self.time_limit_s, self.near_miss_m = ego_route, time_limit_s, near_miss_m
        self.warmup_s, self.ego_speed, self.visible_m = warmup_s, ego_speed, visible_m
        self.timing_in_info = timing_in_info
        per_ped = 5 + n_paths * path_points * 2 + n_paths
        self.obs_size = 6 + max_peds * per_ped + 4
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.obs_size,), dtype=np.float32)
        self.action_space = spaces.Box(np.float32(-6.0), np.float32(3.0), shape=(1,), dtype=np.float32)
        self._predictor = None
        self._work = None
        self._net = None
        self._ls = None
        self._cleanup = None

    # -- setup ---------------------------------------------------------------------------------
    def _load_predictor(self):
        p = self.predictor_arg
        if p is None:
            return None
        if isinstance(p, str) and p == "cv":
            from tasnsc import ConstantVelocity

            return ConstantVelocity()
        if isinstance(p, (str, Path)):
            from tasnsc.modelfile import read_model

            return read_model(p)
        return p  # a fitted predictor object

    def _ensure_network(self):
        if self._net is None:
            if self._work is None:
                _sweep_env_folders()
                self._work = Path(tempfile.mkdtemp(prefix=f"{WORK_PREFIX}{os.getpid()}-"))
                self._cleanup = weakref.finalize(self, shutil.rmtree, str(self._work), ignore_errors=True)
            self._net = build(self.scenario, self._work / "net")
            self._predictor = self._load_predictor()

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        simmod.claim_sumo(self)  # one simulation per process: refuse before touching another env's run
        try:
            return self._reset()
        except BaseException:
            self.close()  # a failed reset leaves no simulation and no temporary folder
            raise

    def _reset(self):
        self._ensure_network()
        sumo_seed = int(self.np_random.integers(0, 2**31 - 1))
        rng = np.random.default_rng(sumo_seed)
        spec = self.scenario.with_overrides(seed=sumo_seed % 100000)
        walkers = simmod.draw_walkers(spec, rng, self._net)
        routes = self._work / "routes.rou.xml"
        simmod.write_routes(spec, walkers, routes, rng, self._net)
        self._ls = ls = simmod.start_sumo(simmod.sumo_args(self._net.net_file, routes, sumo_seed % 100000,
                                                           pedestrians=spec.pedestrians), owner=self)
        self._ctrl = simmod.SignalController(spec, ls, self._net)
        self._t = 0.0
        self._hist: dict[str, deque] = {}
        self._pending: deque = deque()
        for _ in range(int(round(self.warmup_s / simmod.DT))):
            self._advance()
        frm, to = ROUTES[self.ego_route]
        ls.route.add("ego_route", [frm, to])
        ls.vehicle.add("ego", "ego_route", typeID="car", departLane="best", departPos="5", departSpeed=str(self.ego_speed))
        ls.vehicle.setSpeedMode("ego", 0)  # ignore right of way, lights and foes: the planner decides
        ls.vehicle.setLaneChangeMode("ego", 0)
        ls.vehicle.setColor("ego", (255, 0, 0, 255))
        self._advance()
        self._speed = self.ego_speed
        self._elapsed = 0.0
        self._collisions = 0
        self._contacts = 0
        self._exit = to
        self._cross_arm = int(to[3:])  # the crosswalk over the exit arm
        obs, info = self._observe(0.0)
        return obs, info

    def _check_action(self, action) -> float:
        if action is None:
            raise InvalidAction("action None: expected one acceleration in m/s^2, an array of shape (1,)")
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidAction(f"action {action!r}: expected one acceleration in m/s^2, an array of shape (1,) "
                                f"within [-6, 3] (values outside are clipped)") from None
        if arr.shape not in ((1,), ()):
            raise InvalidAction(f"action of shape {arr.shape}: expected shape (1,), one acceleration in m/s^2")
        if not np.isfinite(arr).all():
            raise InvalidAction(f"action {arr.tolist()}: expected a finite acceleration in m/s^2 "
                                "(NaN or infinite given); the episode is unchanged")
        return float(np.clip(arr.reshape(-1)[0], -6.0, 3.0))

    def step(self, action):
        if self._ls is None:
            raise gym.error.ResetNeeded("step() called before reset() or after close(); call reset() first")
        a = self._check_action(action)
        ls = self._ls
        v0 = self._speed
        self._speed = float(np.clip(v0 + a * simmod.DT, 0.0, 20.0))
        ls.vehicle.setSpeed("ego", self._speed)
        before = ls.vehicle.getDistance("ego")
        self._advance()
        self._elapsed += simmod.DT
        ego_alive = "ego" in ls.vehicle.getIDList()
        progress = (ls.vehicle.getDistance("ego") - before) if ego_alive else 0.0
        obs, info = self._observe(a)
        collided = info["collision_this_step"]
        reward = 0.1 * progress
        if collided:
            reward -= 100.0
        if info["min_distance_m"] < self.near_miss_m:
            reward -= 1.0
        if a < -3.0:
            reward -= 0.05 * (abs(a) - 3.0)
        done = (not ego_alive) or (ls.vehicle.getRoadID("ego") == self._exit and ls.vehicle.getLanePosition("ego") > 15.0)
        terminated = bool(done or collided)
        truncated = bool(not terminated and self._elapsed >= self.time_limit_s)
        info["cleared"] = bool(done)
        return obs, float(reward), terminated, truncated, info

    def close(self):
        if self._ls is not None:
            simmod.close_sumo()
            self._ls = None
        simmod.release_sumo(self)
        if self._work is not None:
            shutil.rmtree(self._work, ignore_errors=True)
            if self._cleanup is not None:
                self._cleanup.detach()
            self._work = None
            self._net = None

    # -- internals -----------------------------------------------------------------------------
    def _advance(self):
        ls = self._ls
        self._signals = self._ctrl.apply(self._t) or getattr(self, "_signals", {})
        ls.simulationStep()
        self._t = round(self._t + simmod.DT, 1)
        n = int(round(2.5 / simmod.DT)) + 1
        ids = ls.person.getIDList()
        for pid in ids:
            self._hist.setdefault(pid, deque(maxlen=n + 60)).append(ls.person.getPosition(pid))
        for pid in [p for p in self._hist if p not in ids]:
            del self._hist[pid]

    def _ego_state(self):
        ls = self._ls
        if "ego" not in ls.vehicle.getIDList():
            return None
        x, y = ls.vehicle.getPosition("ego")  # front bumper
        ang = np.radians(90.0 - ls.vehicle.getAngle("ego"))  # SUMO: degrees clockwise from north
        return np.array([x, y]), np.array([np.cos(ang), np.sin(ang)])

    def _footprint_distance(self, ego_xy, heading, pts: np.ndarray) -> np.ndarray:
        """Distance (m) from points ``(n, 2)`` to the ego's rectangle, minus the walker radius."""
        centre = ego_xy - heading * EGO_LENGTH / 2
        rel = pts - centre
        lon = rel @ heading
        lat = rel @ np.array([-heading[1], heading[0]])
        dx = np.maximum(np.abs(lon) - EGO_LENGTH / 2, 0.0)
        dy = np.maximum(np.abs(lat) - EGO_WIDTH / 2, 0.0)
        return np.hypot(dx, dy) - PED_RADIUS

    def _observe(self, accel: float):
        ls = self._ls
        obs = np.zeros(self.obs_size, dtype=np.float32)
        info = {"prediction_latency_s": 0.0, "min_distance_m": float("inf"), "collision_this_step": False,
                "prediction_ade_m": None, "prediction_fde_m": None, "sim_time_s": self._t,
                "n_pedestrians": 0}
        st = self._ego_state()
        # signals
        sig = [WALK_VALUE[self._signals.get(f"ped_{x.id}", "red")] for x in self._net.crossings][:4]
        obs[-4:] = np.asarray(sig + [0.0] * (4 - len(sig)), np.float32)
        self._score_predictions(info)
        if st is None:
            info["collisions"] = self._collisions
            info["contacts_while_stopped"] = self._contacts
            if not self.timing_in_info:
                del info["prediction_latency_s"]
            return obs, info
        ego, heading = st
        speed = ls.vehicle.getSpeed("ego")
        cross = self._crossing_for_ego()
        dist_cross = float(np.linalg.norm(np.asarray(cross.centreline).mean(axis=0) - ego)) if cross else 0.0
        obs[:6] = [ego[0], ego[1], speed, heading[0], heading[1], dist_cross]
        ids = list(self._hist)
        if ids:
            pos = np.array([self._hist[p][-1] for p in ids])
            d_all = self._footprint_distance(ego, heading, pos)
            info["min_distance_m"] = float(d_all.min())
            hit = d_all <= 0.0
            sumo_hits = [c for c in ls.simulation.getCollisions() if "ego" in (c.collider, c.victim)
                         and "pedestrian" in (c.colliderType, c.victimType)]
            if hit.any() or sumo_hits:
                if speed > MOVING_MS:  # the ego drove into a walker
                    self._collisions += 1
                    info["collision_this_step"] = True
                else:  # a walker walked into the stopped ego (SUMO walkers do not avoid it)
                    self._contacts += 1
            near = np.hypot(*(pos - ego).T) <= self.visible_m
            order = [i for i in np.argsort(d_all) if near[i]][:self.max_peds]
            info["n_pedestrians"] = len(order)
            sel = [ids[i] for i in order]
            preds = self._predict(sel, info)
            per_ped = 5 + self.n_paths * self.path_points * 2 + self.n_paths
            stride = max(1, int(round(50 / self.path_points)))
            for k, pid in enumerate(sel):
                h = np.asarray(self._hist[pid])
                v = (h[-1] - h[-min(len(h), 11)]) / (max(1, min(len(h), 11) - 1) * simmod.DT)
                base = 6 + k * per_ped
                obs[base:base + 5] = [1.0, h[-1][0] - ego[0], h[-1][1] - ego[1], v[0], v[1]]
                if preds is not None:
                    p = preds[k]
                    top = np.argsort(-p.weights)[:self.n_paths]
                    paths = p.paths[top][:, stride - 1::stride][:, :self.path_points] - ego
                    blk = np.zeros((self.n_paths, self.path_points, 2), np.float32)
                    blk[:len(top), :paths.shape[1]] = paths
                    obs[base + 5:base + 5 + blk.size] = blk.ravel()
                    w = np.zeros(self.n_paths, np.float32)
                    w[:len(top)] = p.weights[top]
                    obs[base + 5 + blk.size:base + per_ped] = w
        info["collisions"] = self._collisions
        info["contacts_while_stopped"] = self._contacts
        if not self.timing_in_info:
            del info["prediction_latency_s"]
        return obs, info

    def _crossing_for_ego(self):
        for x in self._net.crossings:
            if self._net.crossing_arm.get(x.id) == self._cross_arm:
                return x
        return None

    def _predict(self, sel: list[str], info: dict):
        if self._predictor is None or not sel:
            return None
        n = int(round(2.5 / simmod.DT)) + 1
        obs_list, corners, signals = [], [], []
        for pid in sel:
            h = np.asarray(self._hist[pid])[-n:]
            if len(h) < n:  # pad a young track by holding its first position
                h = np.vstack([np.repeat(h[:1], n - len(h), axis=0), h])
            obs_list.append(h)
            c = self._nearest_corner(h[-1])
            corners.append(c)
            signals.append(self._walk(c))
        t0 = time.perf_counter()
        preds = self._predictor.predict_batch(obs_list, corners, signals)
        info["prediction_latency_s"] = time.perf_counter() - t0
        for pid, p in zip(sel, preds):
            self._pending.append((self._t + 5.0, pid, p.paths[int(np.argmax(p.weights))], len(self._hist[pid])))
        return preds

    def _nearest_corner(self, xy):
        pts = np.array([c.point for c in self._net.corners])
        return self._net.corners[int(np.argmin(np.hypot(*(pts - xy).T)))]

    def _walk(self, corner) -> np.ndarray:
        out = np.zeros(2)
        for k, cid in enumerate((corner.crossing1, corner.crossing2)):
            if cid is not None:
                out[k] = WALK_VALUE[self._signals.get(f"ped_{cid}", "red")]
        return out

    def _score_predictions(self, info: dict):
        """Errors of predictions whose horizon ended now, against the walkers' actual paths."""
        ades, fdes = [], []
        while self._pending and self._pending[0][0] <= self._t + 1e-9:
            _, pid, best, n_then = self._pending.popleft()
            h = self._hist.get(pid)
            if h is None:
                continue
            actual = np.asarray(h)[-(len(best)):]
            if len(actual) < len(best):
                continue
            ades.append(float(np.linalg.norm(actual - best, axis=1).mean()))
            fdes.append(float(np.linalg.norm(actual[-1] - best[-1])))
        if ades:
            info["prediction_ade_m"] = float(np.mean(ades))
            info["prediction_fde_m"] = float(np.mean(fdes))
