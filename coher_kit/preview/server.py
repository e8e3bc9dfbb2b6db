"""The viser viewer: a thin GUI over `stages` + `draw` (what is drawn is decided in `convert`).

Binds 127.0.0.1 unless told otherwise (viser's own default is every interface). The curriculum
file is watched: a valid change redraws, an invalid one lists its problems in the panel and keeps
the last good scene.
"""

from __future__ import annotations

import contextlib
import io
import os
import socket
import threading
import time
from pathlib import Path

import numpy as np
import viser

from coher_kit.curriculum.loader import check_file
from coher_kit.curriculum.problems import CurriculumError
from coher_kit.frames import FETCH_WORLD_FROM_TABLE_M
from coher_kit.preview import convert, stages
from coher_kit.preview.draw import SceneDrawer
from coher_kit.preview.policy import RandomPolicy
from coher_kit.preview.stages import StageScene
from coher_kit.sim.compiler import CompileError, check_stage_index

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
POLL_S = 0.5  # how often the curriculum file is checked for changes
# Camera: from the goal side of the table, above, so obstacles (walls along x) and robot both show.
CAMERA_POSITION = (1.85, 0.05, 1.6)
CAMERA_LOOK_AT = FETCH_WORLD_FROM_TABLE_M
PAIRS_DEFAULT, PAIRS_MAX = 50, 500
CUBE_POINT_RGB = (1.0, 0.55, 0.0)  # orange: where cubes start
GOAL_POINT_RGB = (0.85, 0.0, 0.0)  # red, like the target0 site
PAIR_LINE_RGB = (0.35, 0.35, 0.35)
POINT_SIZE_M = 0.012


class PreviewError(ValueError):
    """The viewer cannot start as asked (the message names the option)."""


def check_bindable(host: str) -> None:
    """PreviewError unless this machine can listen on `host` (viser would retry port after port)."""
    try:
        family, _, _, _, addr = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)[0]
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.bind(addr)
    except OSError as e:
        raise PreviewError(f"--host {host}: cannot listen there ({e.strerror or e})") from None


def _problems_markdown(problems) -> str:
    if not problems:
        return ""
    lines = [f"- `{p.format()}`" for p in problems]
    errors = sum(p.severity == "error" for p in problems)
    head = f"**{errors} error(s): showing the last valid version**" if errors else "**warnings**"
    return head + "\n\n" + "\n".join(lines)


def stage_markdown(scene: StageScene) -> str:
    """The side panel's description of one stage: delta and the obstacle list (table frame)."""
    rows = "\n".join(f"- {o.describe()}" for o in scene.obstacles) or "- none"
    cube = f"  \ncube contacts: {scene.cube_contact}" if scene.cube_contact else ""
    return f"**stage {scene.title}**  \ndelta (promotion success rate): {scene.delta:g}{cube}\n\nobstacles:\n{rows}"


class PreviewServer:
    """A running viewer of one curriculum file; `stop()` frees the port."""

    def __init__(self, path: Path, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 stage: int | None = None, policy=None, poll_s: float | None = POLL_S):
        self.path = Path(path)
        self._stamp = self._file_stamp()  # before reading: an edit during start-up is not missed
        curriculum, problems = check_file(self.path)
        if curriculum is None:
            raise CurriculumError(problems)
        if stage is not None:
            check_stage_index(curriculum, stage)  # before the slow part and before binding a port
        if not 1 <= int(port) <= 65535:
            raise PreviewError(f"--port {port}: must be between 1 and 65535")
        check_bindable(host)
        self.curriculum = curriculum
        self.env = stages.open_env(curriculum)
        if policy is not None and hasattr(policy, "check_fits"):
            policy.check_fits(self.env, getattr(policy, "source", "policy"))
        self.scenes = stages.build_all(curriculum, self.env)
        self.policy = policy
        self.index = 0 if stage is None else stage
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._rollout_cancel = threading.Event()
        self._rollout_thread: threading.Thread | None = None
        self._round = 0  # sample/rollout clicks so far: each click draws new seeds, reproducibly

        with quiet():  # viser prints its own banner; the command prints the one real URL
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.host = host
        self.server.scene.set_up_direction("+z")
        # The cameras are given for the Fetch world; the same view of the table in the scene's frame.
        shift = np.subtract(self.env.world_from_table_m, FETCH_WORLD_FROM_TABLE_M)
        self.server.initial_camera.position = tuple(np.add(CAMERA_POSITION, shift))
        self.server.initial_camera.look_at = tuple(np.add(CAMERA_LOOK_AT, shift))
        self.drawer = SceneDrawer(self.server.scene)
        self._build_gui()
        self._show_problems(problems)
        self.show_stage(self.index)
        self._watcher = None
        if poll_s:
            self._watcher = threading.Thread(target=self._watch, args=(poll_s,), name="preview-watch", daemon=True)
            self._watcher.start()

    # --- GUI -------------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        self.gui_title = gui.add_markdown(self._title())
        self.gui_stage = gui.add_dropdown("stage", [s.title for s in self.scenes], initial_value=self.scenes[self.index].title)
        self.gui_prev = gui.add_button("previous stage")
        self.gui_next = gui.add_button("next stage")
        self.gui_info = gui.add_markdown("")
        self.gui_regions = gui.add_checkbox("sampling regions", True, hint="object region yellow, goal region blue")
        with gui.add_folder("tasks"):
            self.gui_pairs = gui.add_slider("pairs", 1, PAIRS_MAX, 1, PAIRS_DEFAULT)
            self.gui_sample = gui.add_button("sample pairs", hint="cube starts (orange) and goals (red) drawn by the env's own resets")
            self.gui_clear = gui.add_button("clear pairs")
            who = "policy" if self.policy is not None else "random"
            self.gui_rollout = gui.add_button(f"play rollout ({who})")
            self.gui_task_info = gui.add_markdown("")
        self.gui_problems = gui.add_markdown("")

        @self.gui_sample.on_click
        def _(_event) -> None:
            self.sample_pairs(int(self.gui_pairs.value))

        @self.gui_clear.on_click
        def _(_event) -> None:
            self.clear_pairs()

        @self.gui_rollout.on_click
        def _(_event) -> None:
            self.start_rollout()

        @self.gui_stage.on_update
        def _(_event) -> None:
            titles = [s.title for s in self.scenes]
            if self.gui_stage.value in titles and titles.index(self.gui_stage.value) != self.index:
                self.show_stage(titles.index(self.gui_stage.value))

        @self.gui_prev.on_click
        def _(_event) -> None:
            self.show_stage(max(self.index - 1, 0))

        @self.gui_next.on_click
        def _(_event) -> None:
            self.show_stage(min(self.index + 1, len(self.scenes) - 1))

        @self.gui_regions.on_update
        def _(_event) -> None:
            self.drawer.set_role_visible(convert.REGION_ROLES, self.gui_regions.value)

    def _title(self) -> str:
        return f"**{self.curriculum.name}** ({self.curriculum.task}, {len(self.scenes)} stages)  \n`{self.path.name}`"

    def _show_problems(self, problems) -> None:
        self.gui_problems.content = _problems_markdown(problems)

    # --- stages ----------------------------------------------------------------------------------
    def show_stage(self, index: int) -> None:
        """Draw stage `index` of the last valid curriculum and update the panel."""
        self.cancel_rollout()
        with self._lock:
            self.index = index
            scene = self.scenes[index]
            self.clear_pairs()
            self.drawer.sync(scene.prims)
            self.gui_info.content = stage_markdown(scene)
            if self.gui_stage.value != scene.title:
                self.gui_stage.value = scene.title

    @property
    def scene(self) -> StageScene:
        return self.scenes[self.index]

    # --- tasks: sampled pairs and rollouts (through the env's public API) -----------------------
    def sample_pairs(self, n: int) -> tuple:
        """Draw n (cube, goal) pairs of the shown stage and show them; returns the arrays (world, m)."""
        self.cancel_rollout()  # the env is shared: never reset it under a playing episode
        with self._lock:
            self._round += 1
            cubes, goals = stages.sample_tasks(self.env, self.index, n, seed=self._round * 100_000)
            scene = self.server.scene
            scene.add_point_cloud("/tasks/cubes", cubes, CUBE_POINT_RGB, point_size=POINT_SIZE_M, point_shape="circle")
            scene.add_point_cloud("/tasks/goals", goals, GOAL_POINT_RGB, point_size=POINT_SIZE_M, point_shape="circle")
            scene.add_line_segments("/tasks/pairs", np.stack([cubes, goals], axis=1), PAIR_LINE_RGB, thickness=1.0,
                                    thickness_units="screen")
            what = "gripper start" if not self.env.has_object else "cube (orange)"
            self.gui_task_info.content = f"{n} tasks of stage {self.index}: {what} -> goal (red)"
        return cubes, goals

    def clear_pairs(self) -> None:
        self.server.scene.remove_by_name("/tasks")
        self.gui_task_info.content = ""

    def start_rollout(self) -> threading.Thread | None:
        """Play one episode of the shown stage in a background thread (ignored while one plays)."""
        with self._lock:
            if self._rollout_thread is not None and self._rollout_thread.is_alive():
                return None
            self._round += 1
            self._rollout_cancel.clear()
            policy = self.policy if self.policy is not None else RandomPolicy(seed=self._round)
            self._rollout_thread = threading.Thread(
                target=self._play, args=(self.index, policy, self._round), name="preview-rollout", daemon=True)
            self._rollout_thread.start()
            return self._rollout_thread

    def _play(self, index: int, policy, seed: int) -> None:
        scene = self.scenes[index]
        movers = convert.moving(scene.model, list(scene.prims)) + [p for p in scene.prims if p.role == "goal"]
        info, t = {}, -1
        next_frame = time.monotonic()
        for t, info in stages.rollout(self.env, index, policy, seed):
            if self._rollout_cancel.is_set() or self._stop.is_set():
                return
            with self._lock, self.server.atomic():
                self.drawer.update_poses(self.env.data, movers)
            next_frame += self.env.dt  # real time: one env step is 0.04 s of Fetch time
            time.sleep(max(0.0, next_frame - time.monotonic()))
        ok = "success" if info.get("is_success") else "no success"
        self.gui_task_info.content = f"rollout (seed {seed}) of stage {index}: {t + 1} steps, {ok}"

    def cancel_rollout(self) -> None:
        thread = self._rollout_thread
        if thread is not None and thread.is_alive() and thread is not threading.current_thread():
            self._rollout_cancel.set()
            thread.join(timeout=5)

    # --- live reload -----------------------------------------------------------------------------
    def _file_stamp(self):
        try:
            st = os.stat(self.path)
        except OSError:
            return None
        return (st.st_mtime_ns, st.st_size)

    def _watch(self, poll_s: float) -> None:
        while not self._stop.wait(poll_s):
            stamp = self._file_stamp()
            if stamp != self._stamp:
                self._stamp = stamp
                self.reload()

    def reload(self) -> bool:
        """Re-validate the file; True when the scene was redrawn, False when the last good one stays."""
        curriculum, problems = check_file(self.path)
        if curriculum is None:
            self._show_problems(problems)
            return False
        try:
            env = stages.open_env(curriculum)
            scenes = stages.build_all(curriculum, env)
        except (CompileError, ValueError) as e:
            self.gui_problems.content = f"**cannot compile: showing the last valid version**\n\n- `{self.path}: {e}`"
            return False
        self.cancel_rollout()
        with self._lock:
            self.curriculum, self.env, self.scenes = curriculum, env, scenes
            self.gui_title.content = self._title()
            self.gui_stage.options = [s.title for s in scenes]
            self._show_problems(problems)
            self.show_stage(min(self.index, len(scenes) - 1))
        return True

    # --- lifetime --------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port actually bound (viser moves to the next free one when the asked one is busy)."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        # A wildcard bind is reachable under the machine's name, not under "0.0.0.0".
        host = socket.gethostname() if self.host in ("0.0.0.0", "::", "") else self.host
        return f"http://{host}:{self.port}"

    def stop(self) -> None:
        self._stop.set()
        self.cancel_rollout()
        if self._watcher is not None:
            self._watcher.join(timeout=5)
        with quiet():
            self.server.stop()


def quiet():
    """Silence viser's own prints (banner, "Server stopped") on stdout."""
    return contextlib.redirect_stdout(io.StringIO())
