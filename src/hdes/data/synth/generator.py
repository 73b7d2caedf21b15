"""Synthetic RGB-D sequences of posed people in indoor scenes, written in the hdes format.

Frame i belongs to sequence i // sequence_length. Everything about a sequence (room,
camera, people, their paths) comes from an RNG seeded by (seed, sequence); per-frame noise
from (seed, sequence, frame). Any frame can therefore be rendered alone, by any worker or
machine, bit-identically, and a rerun skips the frames whose record already exists.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import signal
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..format import FORMAT, FrameRecord, depth_to_png, frame_paths, write_png, write_text
from ..people import measure_people
from ..splits import finalize
from .bodies import BodyModel, PersonLook
from .presets import BODY_HEIGHTS, SCENARIOS, SynthPreset, get_preset
from .render import Camera, PersonMesh, render
from .scene import FABRIC_COLOURS, Material, add_chair, add_clutter, sample_room
from .sensor import camera_effects, camera_response

STATIONARY = ("stand", "sit", "bend", "arms_up", "wave")
VARIED_STATIONARY = STATIONARY + ("crouch", "lie")
ROOM_KINDS = ("room", "lab", "corridor")
WALK_SPEED_M_S = (0.6, 1.4)
STRIDE_M = 1.3  # distance of one gait cycle
NEAREST_PERSON_M = 0.35  # how close to the camera people may stand with --randomize or --person-distance
NEAR_SENSOR_MIN_M = 0.3  # the depth sensor's nearest reading then


@dataclass(frozen=True)
class SynthConfig:
    preset: str = "cad60"
    frames: int = 100
    start: int = 0  # first frame index; disjoint [start, start + frames) ranges merge into one dataset
    seed: int = 0
    width: int | None = None
    height: int | None = None
    min_people: int | None = None
    max_people: int | None = None
    clean_depth: bool = False
    sequence_length: int | None = None
    scenario: str = "random"  # or "approach": one person walks up to the camera, another crosses
    #: people's distance from the camera (m, min and max) instead of the preset's; they may then stand
    #: from NEAREST_PERSON_M in front of it, cut by the image border, and the depth sensor reads from
    #: NEAR_SENSOR_MIN_M
    person_distance_m: tuple[float, float] | None = None
    #: domain randomisation: any room kind with varied surfaces, posters, windows and clutter; camera
    #: 0.3-2.5 m high, pitch -15..30 deg down, roll +-5 deg, hfov 45-100 deg; 1-4 people from 0.4 m,
    #: cut by the border, crouching and lying, hard negatives beside them; camera effects
    randomize: bool = False
    #: how people's ages and heights are drawn (presets.BODY_HEIGHTS): "who" as anny's WHO-calibrated
    #: distribution has them (adults 1.74 / 1.63 m, 18-77 years); "uniform", the sets before sitting 22
    body_heights: str = "uniform"

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {self.scenario!r}; choose one of: {', '.join(SCENARIOS)}")
        if self.body_heights not in BODY_HEIGHTS:
            raise ValueError(f"--body-heights {self.body_heights}: choose one of: {', '.join(BODY_HEIGHTS)}")
        if self.person_distance_m is not None:
            near, far = self.person_distance_m
            if not NEAREST_PERSON_M <= near < far:
                raise ValueError(f"--person-distance {near} {far}: give MIN MAX in metres, "
                                 f"{NEAREST_PERSON_M} <= MIN < MAX")

    def resolved_preset(self) -> SynthPreset:
        preset = get_preset(self.preset).at_size(self.width, self.height)
        if self.sequence_length:
            preset = replace(preset, sequence_length=self.sequence_length)
        if self.person_distance_m is not None:
            preset = replace(preset, person_distance_m=tuple(self.person_distance_m),
                             sensor=replace(preset.sensor, min_range_m=NEAR_SENSOR_MIN_M))
        if self.randomize:
            preset = replace(preset, room_kinds=ROOM_KINDS, people=(1, 4), person_distance_m=(0.4, 7.0),
                             camera_height_m=(0.3, 2.5),
                             sensor=replace(preset.sensor, min_range_m=NEAR_SENSOR_MIN_M))
        return preset

    @property
    def folder_suffix(self) -> str:
        """What a set's folder name ends with, so that a set and its twin with other bodies sit side
        by side: "" for the uniform bodies, "-who" for WHO-calibrated ones."""
        return "" if self.body_heights == "uniform" else f"-{self.body_heights}"

    def identity(self) -> dict:
        """The options that decide frame content (frames, start and workers do not)."""
        data = asdict(self)
        data.pop("frames")
        data.pop("start")
        if self.person_distance_m is not None:
            data["person_distance_m"] = list(self.person_distance_m)  # as dataset.json reads back
        return data


@dataclass(frozen=True)
class PersonPlan:
    look: PersonLook
    activity: str
    start_xy: tuple[float, float]
    heading: float  # walking direction (rad, world), or facing direction when stationary
    speed_m_s: float
    phase0: float
    colours: np.ndarray  # (V, 3) per-vertex RGB of this look


@dataclass
class SequencePlan:
    room: object
    camera: Camera
    people: list[PersonPlan]
    exposure: float
    sway: np.ndarray = field(default_factory=lambda: np.zeros(6))


def _facing_yaw(heading: float) -> float:
    """Model yaw that makes anny's -y front point along `heading`."""
    return heading + math.pi / 2


def _rotate_z(points: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return points @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]], np.float32)


def plan_sequence(body: BodyModel, preset: SynthPreset, config: SynthConfig, sequence: int) -> SequencePlan:
    rng = np.random.default_rng([config.seed, sequence])
    kind = preset.room_kinds[rng.integers(len(preset.room_kinds))]
    room = sample_room(rng, kind, preset.max_depth_m, varied=config.randomize)
    while config.scenario == "approach" and (room.length_m < 7.0 or room.width_m < 5.0):
        room = sample_room(rng, kind, preset.max_depth_m, varied=config.randomize)
    height = float(rng.uniform(*preset.camera_height_m))
    yaw = float(rng.uniform(-0.25, 0.25))
    pitch = float(np.clip(math.atan2(height - 1.0, 3.5) + rng.uniform(-0.05, 0.1), 0.0, 0.45))
    cam_x = float(rng.uniform(-0.3, 0.3) * room.width_m / 2)
    intrinsics, roll = preset.intrinsics(), 0.0
    if config.randomize:
        pitch = float(np.clip(math.atan2(height - 1.0, 3.0) + rng.uniform(-0.2, 0.2), math.radians(-15),
                              math.radians(30)))
        roll = float(rng.uniform(-1, 1) * math.radians(5))
        focal = preset.width / (2 * math.tan(math.radians(rng.uniform(45, 100)) / 2))
        intrinsics = replace(intrinsics, fx=focal, fy=focal)
    camera = Camera(intrinsics, preset.width, preset.height, (cam_x, -0.3, height), yaw, pitch, roll)

    low = config.min_people or preset.people[0]
    high = max(low, config.max_people or preset.people[1])
    count = int(rng.integers(low, high + 1))
    if config.randomize and config.min_people is None and config.max_people is None and rng.random() < 0.4:
        count = 1  # single-person frames stay common
    hfov = 2 * math.atan(preset.width / (2 * intrinsics.fx))
    near_y = -0.3 + NEAREST_PERSON_M if config.randomize or config.person_distance_m else room.floor_y[0]
    duration = preset.sequence_length * preset.frame_dt_s
    people: list[PersonPlan] = []
    if config.scenario == "approach":
        return _approach_plan(body, rng, room, camera, duration, config.body_heights)
    for _ in range(count):
        look = PersonLook.sample(rng, config.body_heights)
        stationary = VARIED_STATIONARY if config.randomize else STATIONARY
        spread = 1.1 if config.randomize else 0.75  # > 1: some people are cut by the image border
        for _attempt in range(30):
            activity = ("walk" if rng.random() < (0.6 if kind != "room" else 0.4)
                        else stationary[rng.integers(len(stationary))])
            if config.randomize:
                distance = float(np.exp(rng.uniform(*np.log(preset.person_distance_m))))
            else:
                distance = rng.uniform(*preset.person_distance_m)
            lateral = rng.uniform(-spread, spread) * distance * math.tan(hfov / 2)
            x = cam_x + distance * math.sin(yaw) + lateral * math.cos(yaw)
            y = -0.3 + distance * math.cos(yaw) - lateral * math.sin(yaw)
            speed = float(rng.uniform(*WALK_SPEED_M_S)) if activity == "walk" else 0.0
            heading = float(rng.uniform(-math.pi, math.pi))
            if activity == "sit":
                heading = -math.pi / 2 if rng.random() < 0.7 else math.pi / 2  # face the camera or away
            end = (x + speed * duration * math.cos(heading), y + speed * duration * math.sin(heading))
            inside = lambda px, py: (room.floor_x[0] <= px <= room.floor_x[1]  # noqa: E731
                                     and near_y <= py <= room.floor_y[1])
            if speed and not inside(*end):
                heading += math.pi
                end = (x + speed * duration * math.cos(heading), y + speed * duration * math.sin(heading))
            clear = all(math.dist((x, y), p.start_xy) > 0.8 for p in people)
            if inside(x, y) and inside(*end) and clear:
                break
        people.append(PersonPlan(look, activity, (float(x), float(y)), heading, speed, float(rng.random()),
                                  body.colours(look)))
        if activity == "sit":
            seat_h, front, back = body.seat(body.posed(look, "sit", 0.0))
            mirror = 1.0 if heading < 0 else -1.0  # heading -pi/2: yaw 0, model y = world y
            fabric = Material("fabric", tuple(float(c) for c in FABRIC_COLOURS[rng.integers(len(FABRIC_COLOURS))]),
                              (0.3, 0.3, 0.3), 0.05)
            add_chair(room.meshes, x, y + mirror * front, y + mirror * back, seat_h, fabric, sofa=rng.random() < 0.3)
    if not config.randomize:
        return SequencePlan(room, camera, people, float(rng.uniform(0.8, 1.3)), rng.uniform(0, 2 * math.pi, 6))
    for person in people:  # hard negatives: objects and furniture standing beside people
        if person.speed_m_s == 0 and rng.random() < 0.5:
            side = rng.choice([-1.0, 1.0]) * rng.uniform(0.55, 0.9)
            add_clutter(rng, room.meshes, person.start_xy[0] + side, person.start_xy[1] + rng.uniform(-0.3, 0.3))
    if people and rng.random() < 0.3:  # an occluder between the camera and someone
        target = people[int(rng.integers(len(people)))].start_xy
        share = rng.uniform(0.4, 0.7)
        add_clutter(rng, room.meshes, cam_x + share * (target[0] - cam_x), -0.3 + share * (target[1] + 0.3))
    return SequencePlan(room, camera, people, float(rng.uniform(0.5, 1.8)), rng.uniform(0, 2 * math.pi, 6))


def _approach_plan(body: BodyModel, rng: np.random.Generator, room, camera: Camera, duration: float,
                   body_heights: str) -> SequencePlan:
    """One person walks from ~6 m up to ~1.5 m in front of the camera; another crosses at ~3 m."""
    cam_x, cam_y, _ = camera.position
    walker, crosser = PersonLook.sample(rng, body_heights), PersonLook.sample(rng, body_heights)
    start_y, end_y = cam_y + 6.0, cam_y + 1.5
    x0, x1 = room.floor_x
    people = [
        PersonPlan(walker, "walk", (cam_x + 0.3, start_y), -math.pi / 2, (start_y - end_y) / duration,
                   float(rng.random()), body.colours(walker)),
        PersonPlan(crosser, "walk", (x0, cam_y + 3.2), 0.0, (x1 - x0) / duration, float(rng.random()),
                   body.colours(crosser)),
    ]
    return SequencePlan(room, Camera(camera.intrinsics, camera.width, camera.height, camera.position, 0.0,
                                     camera.pitch), people, 1.0, rng.uniform(0, 2 * math.pi, 6))


def frame_people(body: BodyModel, plan: SequencePlan, t: float) -> list[PersonMesh]:
    meshes = []
    for person in plan.people:
        x, y = person.start_xy
        x += person.speed_m_s * t * math.cos(person.heading)
        y += person.speed_m_s * t * math.sin(person.heading)
        phase = (person.phase0 + (person.speed_m_s * t / STRIDE_M if person.speed_m_s else 0.3 * t)) % 1.0
        vertices = body.posed(person.look, person.activity, phase)
        if person.activity == "lie":  # on the floor, on the back: the front (-y) turns up, the head along +y
            vertices = np.stack([vertices[:, 0], vertices[:, 2], -vertices[:, 1]], 1)
            vertices[:, 2] -= vertices[:, 2].min()
        vertices = _rotate_z(vertices, _facing_yaw(person.heading))
        vertices += np.array([x, y, 0.0], np.float32)
        meshes.append(PersonMesh(vertices, body.faces, person.colours))
    return meshes


def moved_camera(plan: SequencePlan, t: float) -> Camera:
    """The sequence's camera with a slow hand-held drift (about 1 degree, 2 cm)."""
    c, a = plan.camera, plan.sway
    x, y, z = c.position
    return Camera(c.intrinsics, c.width, c.height,
                  (x + 0.02 * math.sin(0.9 * t + a[0]), y + 0.02 * math.sin(0.7 * t + a[1]),
                   z + 0.01 * math.sin(1.1 * t + a[2])),
                  c.yaw + 0.017 * math.sin(0.8 * t + a[3]), c.pitch + 0.009 * math.sin(0.6 * t + a[4]), c.roll)


class FrameRenderer:
    """Renders frames of one configuration; keeps the body model and the last sequence plan."""

    def __init__(self, config: SynthConfig, body: BodyModel | None = None):
        self.config = config
        self.preset = config.resolved_preset()
        self.body = body or BodyModel()
        self._plans: dict[int, SequencePlan] = {}

    def plan(self, sequence: int) -> SequencePlan:
        if sequence not in self._plans:
            self._plans = {sequence: plan_sequence(self.body, self.preset, self.config, sequence)}
        return self._plans[sequence]

    def frame(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, FrameRecord]:
        """(rgb uint8 (H, W, 3), depth metres (H, W), instance mask uint8 (H, W), record) of frame `index`."""
        preset = self.preset
        sequence, step = divmod(index, preset.sequence_length)
        plan = self.plan(sequence)
        t = step * preset.frame_dt_s
        camera = moved_camera(plan, t)
        people = frame_people(self.body, plan, t)
        rendering = render(camera, plan.room.meshes, plan.room.lights, plan.room.light_power, people,
                           light_tints=plan.room.light_tints)
        rng = np.random.default_rng([self.config.seed, sequence, step, 1])
        exact = preset.sensor.clean(rendering.depth_m)
        depth = exact if self.config.clean_depth else preset.sensor.measure(rendering.depth_m, rendering.albedo, rng)
        rgb = camera_response(rendering.rgb, rng, plan.exposure)
        if self.config.randomize:
            rgb = camera_effects(rgb, rng)
        activities = {str(i): p.activity for i, p in enumerate(plan.people, start=1)}
        record = FrameRecord(
            frame=f"{index:06d}", sequence=f"{preset.name}-{self.config.seed}-{sequence:05d}",
            width=preset.width, height=preset.height, intrinsics=camera.intrinsics,
            people=measure_people(exact, rendering.instance, camera.intrinsics),
            extra={"synthetic": True, "room": plan.room.kind, "activities": activities,
                   "camera_height_m": round(camera.position[2], 4),
                   "camera_pitch_deg": round(math.degrees(camera.pitch), 3),
                   "camera_roll_deg": round(math.degrees(camera.roll), 3)},
        )
        return rgb, depth, rendering.instance, record


def write_frame(root: Path, rgb: np.ndarray, depth_m: np.ndarray, mask: np.ndarray, record: FrameRecord) -> None:
    """Write one frame's files, the record last, each atomically."""
    paths = frame_paths(root, record.frame)
    write_png(paths["rgb"], rgb)
    write_png(paths["depth"], depth_to_png(depth_m))
    write_png(paths["mask"], mask)
    write_text(paths["record"], record.to_json())


_worker: dict[str, object] = {}


def _exit_with(parent_pid: int) -> None:
    """Ends this worker as soon as the process that started it is gone (killed with -9, say),
    instead of rendering on, orphaned, into a pipe nobody reads."""
    while os.getppid() == parent_pid:
        time.sleep(0.5)
    os._exit(0)


def _init_worker(config: SynthConfig, root: str, parent_pid: int) -> None:
    threading.Thread(target=_exit_with, args=(parent_pid,), daemon=True).start()
    # a result sent after the parent died (before _exit_with notices) ends the worker quietly, as
    # SIGPIPE ends any Unix pipeline whose reader is gone, instead of printing a BrokenPipeError
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    _worker["renderer"] = FrameRenderer(config)
    _worker["root"] = Path(root)


def _render_and_write(index: int) -> int:
    renderer: FrameRenderer = _worker["renderer"]  # type: ignore[assignment]
    write_frame(_worker["root"], *renderer.frame(index))  # type: ignore[arg-type]
    return index


def _check_meta(root: Path, config: SynthConfig) -> None:
    preset = config.resolved_preset()
    meta = {"format": FORMAT, "name": root.name, "preset": config.preset, "max_depth_m": preset.max_depth_m,
            "synthetic": config.identity()}
    path = root / "dataset.json"
    if path.exists():
        existing = json.loads(path.read_text())
        # options added to SynthConfig later are absent from older folders: they meant the default
        recorded = {**SynthConfig().identity(), **existing.get("synthetic", {})}
        if recorded != meta["synthetic"]:
            raise ValueError(f"{path}: this folder holds frames generated with other options "
                             f"({existing.get('synthetic')}); use another --out or the same options")
        return
    write_text(path, json.dumps(meta, indent=2, sort_keys=True) + "\n")


def generate(config: SynthConfig, out: Path, *, workers: int = 1, progress: bool = True,
             split_by: str = "sequence") -> int:
    """Render frames [start, start + frames) into `out` (skipping finished ones); returns frames rendered."""
    if config.frames < 1:
        raise ValueError(f"--frames must be >= 1, got {config.frames}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_meta(out, config)
    for stale in out.glob("*/.*.tmp"):  # left by a killed run: its frame has no record, so it is redone
        stale.unlink()
    todo = [i for i in range(config.start, config.start + config.frames)
            if not frame_paths(out, f"{i:06d}")["record"].exists()]
    bar = tqdm(total=config.frames, initial=config.frames - len(todo), desc=f"synth {config.preset}",
               unit="frame", disable=None if progress else True)
    if todo and workers <= 1:
        renderer = FrameRenderer(config)
        for index in todo:
            write_frame(out, *renderer.frame(index))
            bar.update()
    elif todo:
        context = multiprocessing.get_context("spawn")  # fork after torch has run threads can deadlock
        with context.Pool(workers, initializer=_init_worker,
                          initargs=(config, str(out), os.getpid())) as pool:
            for _ in pool.imap_unordered(_render_and_write, todo, chunksize=max(1, min(8, len(todo) // workers))):
                bar.update()
    bar.close()
    finalize(out, by=split_by, seed=config.seed)
    return len(todo)
