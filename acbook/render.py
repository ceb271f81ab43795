"""Pictures of a trained agent: one deterministic evaluation episode of a finished run, drawn by
MuJoCo's offscreen renderer, kept as a clip (animated GIF) and a strip of frames (PNG). See chapter 9.

A seed that wrote its policy file (``policy.pt``, :mod:`acbook.policy`) acts from that file alone:
no learner, no checkpoint, no replay buffer. An older seed without one is acted by its learner,
rebuilt from the run's ``spec.yaml`` and its final checkpoint (``ckpt/last.pt``) on the CPU, from
its small state only. Either way the episode runs as an evaluation does: a fresh env of the same
wrapper stack, the training env's observation statistics frozen in, rewards not normalized, the
deterministic action of π in every state; its return is the raw episode return. A run on EnvPool envs is replayed
in one sync copy of gymnasium's env of the same id (EnvPool's physics differs slightly: see
:mod:`acbook.envs`). ``acbook render`` writes the pictures and ``render.json`` into
``<run dir>/render/``, small files committed beside the run's CSVs (checked by
:func:`acbook.experiments.store.integrity.render_damage`).

Headless machines render through EGL: importing this module sets ``MUJOCO_GL=egl`` unless it is
set or no libEGL is installed (MuJoCo picks its GL backend when it is first imported, and a backend
whose library is missing breaks that import). When no offscreen context can be made,
:class:`RenderUnavailable` names the cause.
"""

from __future__ import annotations

import ctypes.util
import os

EGL = ctypes.util.find_library("EGL")   # None: no libEGL on this machine
if EGL and not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"     # before mujoco is imported; gymnasium reads it again per renderer

import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from importlib import metadata  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from acbook.experiments.run import checkpoint  # noqa: E402

from acbook.experiments.store import integrity
from acbook.experiments.store import DamagedFile, atomic_write, now, provenance, read_json, write_json  # noqa: E402
from acbook.experiments.store.layout import RunPath  # noqa: E402

NEEDS = "headless rendering needs EGL (Debian: libegl1 and libgl1) and MUJOCO_GL=egl set before mujoco is imported"

__all__ = ["Episode", "NotRenderable", "RenderUnavailable", "check_gl", "final_policy", "final_checkpoint",
           "rebuild_learner", "play",
           "write_clip", "write_strip", "render_run", "CLIP", "STRIP"]

CLIP, STRIP = "clip.gif", "strip.png"
PLAYBACK_FPS = 15          # the clip's default frame rate: every k-th step, k = render_fps / 15
EPISODE_STREAM = 2         # derived_seed(seed, 2): the rendered episode's reset seed (evaluations use 1)


class NotRenderable(Exception):
    """The run cannot be rendered: not finished, or its final checkpoint is missing or not final."""


class RenderUnavailable(RuntimeError):
    """No offscreen rendering here (no EGL, a headless GL error): the message names the cause."""


@dataclass
class Episode:
    """One rendered episode: ``frames`` [H, W, 3] uint8 (the reset state, every ``every``-th step
    and the last one), its raw ``ret``urn and length ``steps``, the reset ``seed``, the env's
    ``render_fps`` (simulated steps per second), the wall time spent rendering and the env id."""

    frames: list[np.ndarray]
    ret: float
    steps: int
    every: int
    seed: int
    render_fps: float
    render_seconds: float
    env_id: str
    distance: float | None = None   # x of the MuJoCo root at the end minus at the start (m)
    source: str = "checkpoint"      # what acted: "policy" (policy.pt) or "checkpoint" (the rebuilt learner)


def learner_name(info: dict, spec, learner: str | None = None, where: str = "run.json") -> str:
    """The learner to rebuild a run with: the one its run.json records, if that is the spec's
    registered algorithm, or the ``learner`` ("module:Class") the caller passed that matches it;
    else NotRenderable. A results folder can come from anyone, and run.json's learner is not
    covered by its checksums: what it names is never imported on its own authority."""
    recorded = info.get("learner") or spec.algo.name
    if recorded == spec.algo.name or (learner is not None and learner == recorded):
        return recorded
    given = f" (--learner {learner!r} does not match it)" if learner is not None else ""
    raise NotRenderable(f"{where}: learner {recorded!r} is not the spec's registered algorithm "
                        f"{spec.algo.name!r}{given}; acbook imports another learner only when you pass "
                        "the same MODULE:CLASS as --learner")


def _run_spec(run_dir: Path):
    """The resolved spec a run wrote (``spec.yaml``); DamagedFile when it is not one."""
    import yaml
    from pydantic import ValidationError

    from acbook.experiments.spec import Spec

    try:
        return Spec.model_validate(yaml.safe_load((run_dir / "spec.yaml").read_text()))
    except (OSError, yaml.YAMLError, ValidationError) as e:
        raise DamagedFile(f"{run_dir / 'spec.yaml'} is not a resolved spec ({type(e).__name__})") from None


def final_policy(run_dir: str | Path, learner: str | None = None):
    """(run.json, :class:`acbook.policy.Policy`) of a finished, intact run that wrote its policy
    file; None when it wrote none (a seed made before policy files). NotRenderable as
    :func:`final_checkpoint` for an unfinished run or a learner that is not the spec's."""
    from acbook import policy

    run_dir = Path(run_dir)
    rj = run_dir / "run.json"
    if not (run_dir / policy.FILE).is_file() or not rj.is_file():
        return None
    info = read_json(rj)
    if info.get("status") != "finished":
        return None   # final_checkpoint names the cause
    integrity.verify(run_dir, info)   # policy.pt is among the checksummed result files
    if policy.FILE not in (info.get("checksums") or {}):
        raise DamagedFile(f"{run_dir / policy.FILE} is not among the files {rj} checksums")
    learner_name(info, _run_spec(run_dir), learner, str(rj))
    try:
        return info, policy.load(run_dir / policy.FILE)
    except (ValueError, KeyError, TypeError, RuntimeError) as e:
        raise DamagedFile(f"{run_dir / policy.FILE}: {e}") from None


def final_checkpoint(run_dir: str | Path, learner: str | None = None):
    """(resolved spec, run.json, final checkpoint state) of a finished, intact run; else NotRenderable
    (also when its learner is neither registered nor the ``learner`` passed: :func:`learner_name`)."""
    run_dir = Path(run_dir)
    rj, ckpt = run_dir / "run.json", run_dir / "ckpt" / checkpoint.LAST
    run_it = integrity.render_command(run_dir, "run")
    if not rj.is_file():
        raise NotRenderable(f"{rj} is missing: there is no run here; make it with `{run_it}`")
    info = read_json(rj)
    if info.get("status") != "finished":
        raise NotRenderable(f"{rj}: the run is {info.get('status')!r}, not finished; finish it with "
                            f"`{run_it}` (it resumes from its last checkpoint), then render it")
    integrity.verify(run_dir, info)
    spec = _run_spec(run_dir)
    learner_name(info, spec, learner, str(rj))
    rebuild = (f"rebuild it by running the seed again: move {run_dir} aside, then `{run_it}` (on the CPU "
               "the rerun reproduces the committed CSVs byte for byte)")
    state = checkpoint.load(run_dir / "ckpt")
    if state is None:
        raise NotRenderable(f"{ckpt} is missing (checkpoints stay out of git); {rebuild}")
    if state.get("spec_hash") != info.get("spec_hash") or state.get("env_steps") != info.get("env_steps"):
        raise NotRenderable(f"{ckpt} is not this run's final checkpoint (env steps {state.get('env_steps')} "
                            f"!= run.json's {info.get('env_steps')}); {rebuild}")
    return spec, info, state


def rebuild_learner(spec, info: dict, state: dict, learner: str | None = None, ckpt: Path | None = None):
    """The run's learner at its final checkpoint, on the CPU, gymnasium sync envs, small state only.
    ``learner``: the "module:Class" a run of another learner was made with (:func:`learner_name`);
    ``ckpt``: the checkpoint file that ``state`` came from, named by a DamagedFile."""
    from acbook.experiments.spec.algos import learner_class

    env = spec.env.model_copy(update={"backend": "gymnasium", "vectorization": "sync"})
    train = spec.train.model_copy(update={"device": "cpu", "warm_start": None})
    learner = learner_class(learner_name(info, spec, learner))(
        spec.model_copy(update={"env": env, "train": train}), int(info["seed"]))
    if not all(hasattr(learner, a) for a in ("act", "loop")):
        learner.close()
        raise NotRenderable(f"learner {info.get('learner')!r} has no act() and env loop to render with")
    small = dict(state["learner"])
    if "generator" in small:   # a CUDA run's generator state does not fit the CPU's; the mode draws nothing
        small["generator"] = learner.generator.get_state()
    try:
        with checkpoint.unpickling(ckpt or Path("ckpt") / checkpoint.LAST):
            learner.load_state_dict(small)
    except DamagedFile:
        learner.close()
        raise
    return learner


def check_gl() -> None:
    """RenderUnavailable, naming the cause, when MuJoCo cannot render offscreen here."""
    gl = os.environ.get("MUJOCO_GL")
    if not gl and not EGL:
        raise RenderUnavailable(f"no libEGL found and MUJOCO_GL is unset; {NEEDS}")
    try:
        import mujoco  # noqa: F401  (imports the GL backend MUJOCO_GL names)
    except Exception as e:   # a backend whose library is missing fails as AttributeError, OSError, ...
        raise RenderUnavailable(f"importing mujoco with MUJOCO_GL={gl!r} failed ({type(e).__name__}: "
                                f"{str(e).strip() or 'no message'}); {NEEDS}") from None


def _frame(env) -> np.ndarray:
    try:
        frame = env.render()[0]
    except Exception as e:   # EGL / GL errors come as ImportError, RuntimeError, OpenGL's GLError, ...
        raise RenderUnavailable(
            f"the env's offscreen renderer failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
            f"{type(e).__name__}: {str(e).strip() or 'no message'}; {NEEDS}") from None
    if not isinstance(frame, np.ndarray) or frame.ndim != 3:
        raise RenderUnavailable(f"the env rendered {type(frame).__name__}, not an RGB array")
    return frame


def _follow(env) -> None:
    """Make the camera track the body that the env's default camera names (``trackbodyid``): its
    free camera would otherwise stay where the episode began while a walker leaves the picture."""
    import mujoco

    for sub in getattr(env.unwrapped, "envs", [env.unwrapped]):
        renderer = getattr(sub.unwrapped, "mujoco_renderer", None)
        config = getattr(renderer, "default_cam_config", None)
        if config is not None and "trackbodyid" in config and getattr(renderer, "camera_id", None) == -1:
            renderer.default_cam_config = {**config, "type": mujoco.mjtCamera.mjCAMERA_TRACKING}
            renderer.camera_id = None   # -1 would reset the camera to free on every frame


def play(run_dir: str | Path, *, size: tuple[int, int] = (320, 240), every: int | None = None,
         seed: int | None = None, learner: str | None = None) -> Episode:
    """One deterministic episode of the run's final policy, a frame every ``every`` steps
    (default: a clip of about 15 frames per simulated second). ``seed``: the env's reset seed
    (default ``derived_seed(run seed, 2)``). ``size``: (width, height) in pixels. ``learner``:
    see :func:`learner_name`."""
    from acbook.learners.rng import derived_seed

    found = final_policy(run_dir, learner)
    if found is None:
        spec, info, state = final_checkpoint(run_dir, learner)
    else:
        info, pi = found
    check_gl()
    seed = derived_seed(int(info["seed"]), EPISODE_STREAM) if seed is None else int(seed)
    w, h = (int(x) for x in size)
    if w < 1 or h < 1:
        raise ValueError(f"render size: expected positive width x height, got {w}x{h}")
    if every is not None and int(every) < 1:
        raise ValueError(f"render every: expected a whole number of steps >= 1, got {every}")
    picture = {"render_mode": "rgb_array", "width": w, "height": h}
    if found is None:
        lrn, env, act = _learner_actor(spec, info, state, learner, Path(run_dir), seed, picture)
        env_id, source = spec.env.id, "checkpoint"
    else:
        lrn, (env, act) = None, _policy_actor(pi, picture)
        env_id, source = pi.env["id"], "policy"
    try:
        return _episode(env, act, seed, every, env_id, source)
    finally:
        env.close()
        if lrn is not None:
            lrn.close()


def _learner_actor(spec, info: dict, state: dict, learner: str | None, run_dir: Path, seed: int, picture: dict):
    """(learner, env, act) for a seed without a policy file: its learner rebuilt from the final
    checkpoint, acting deterministically in a one-env copy of the training env that draws pictures."""
    import torch

    from acbook import envs as _envs
    from acbook.learners.rng import generator

    lrn = rebuild_learner(spec, info, state, learner, ckpt=run_dir / "ckpt" / checkpoint.LAST)
    env = _envs.make_vector_env(spec.env.model_copy(update={"backend": "gymnasium"}), seed, num_envs=1,
                                vectorization="sync", normalize_reward=False, make_kwargs=picture)
    _envs.copy_obs_normalization(lrn.loop.env, env, freeze=True)
    gen = generator(seed)   # act() takes one; the deterministic action draws nothing from it

    def act(o):
        with torch.no_grad():
            return lrn.act(torch.as_tensor(o, dtype=torch.float32), True, gen)
    return lrn, env, act


def _policy_actor(pi, picture: dict):
    """(env, act) for a seed with a policy file: the policy's own env, its actions clipped to the box."""
    env = pi.make_env(1, **picture)
    space = env.single_action_space
    clip = (lambda a: np.clip(a, space.low, space.high)) if hasattr(space, "low") else (lambda a: a)

    def act(o):
        return clip(pi.act(o))   # as the learner's act(): the env gets an action inside its box
    return env, act


def _episode(env, act, seed: int, every: int | None, env_id: str, source: str) -> Episode:
    """One episode of ``act`` in ``env`` from ``reset(seed)``, a frame every ``every`` steps."""
    _follow(env)
    sim = env.unwrapped.envs[0].unwrapped
    fps = float(env.metadata.get("render_fps") or PLAYBACK_FPS)
    every = max(1, round(fps / PLAYBACK_FPS)) if every is None else int(every)
    o, _ = env.reset(seed=seed)
    x0 = x = _root_x(sim)
    t = time.perf_counter()
    frames, spent, steps, ret = [_frame(env)], time.perf_counter() - t, 0, None
    while ret is None:
        o, _, te, tr, step_info = env.step(act(o))
        x = _root_x(sim)   # read before the vector env's next step resets a finished episode
        steps += 1
        if te[0] or tr[0]:
            ret = float(step_info["episode"]["r"][0])
        if steps % every == 0 or ret is not None:
            t = time.perf_counter()
            frames.append(_frame(env))
            spent += time.perf_counter() - t
    distance = None if x0 is None else x - x0
    return Episode(frames, ret, steps, every, seed, fps, spent, env_id, distance, source)


def _root_x(sim) -> float | None:
    """x of a MuJoCo env's root body (``qpos[0]``), None for an env without MuJoCo data."""
    data = getattr(sim, "data", None)
    return float(data.qpos[0]) if data is not None and hasattr(data, "qpos") else None


def _images(frames):
    from PIL import Image

    return [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]


def write_clip(frames, path: str | Path, fps: float, colors: int = 64, max_frames: int = 150) -> tuple[int, int]:
    """An animated GIF of ``frames`` at ``fps`` (looping), each frame reduced to ``colors`` colours,
    written atomically. Beyond ``max_frames`` only every s-th frame is kept, played s times slower,
    so the clip stays small and in real time. Returns (s, milliseconds per frame, a multiple of 10)."""
    from PIL import Image

    stride = max(1, -(-len(frames) // max_frames))
    ms = max(20, int(round(100.0 * stride / fps)) * 10)
    imgs = [im.quantize(colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
            for im in _images(frames[::stride])]
    atomic_write(path, lambda f: imgs[0].save(f, format="GIF", save_all=True, append_images=imgs[1:],
                                              duration=ms, loop=0, optimize=True))
    return stride, ms


def strip_indices(count: int, n: int) -> list[int]:
    """``n`` frame indices spread evenly from the first frame to the last (fewer if there are fewer)."""
    return sorted({int(round(i)) for i in np.linspace(0, count - 1, min(n, count))})


def write_strip(frames, path: str | Path, n: int, height: int | None = None) -> list[int]:
    """``n`` frames side by side in one PNG (each scaled to ``height`` pixels if given), atomically;
    the indices of the frames it shows."""
    from PIL import Image

    if n < 1 or not frames:
        raise ValueError(f"strip: expected n >= 1 and at least one frame, got n={n}, {len(frames)} frames")
    idx = strip_indices(len(frames), n)
    imgs = _images([frames[i] for i in idx])
    if height is not None:
        imgs = [im.resize((max(1, round(im.width * height / im.height)), height), Image.Resampling.LANCZOS)
                for im in imgs]
    gap = 4   # pixels of grey between frames
    out = Image.new("RGB", (sum(im.width for im in imgs) + gap * (len(imgs) - 1), max(im.height for im in imgs)),
                    (128, 128, 128))
    x = 0
    for im in imgs:
        out.paste(im, (x, 0))
        x += im.width + gap
    atomic_write(path, lambda f: out.save(f, format="PNG", optimize=True))
    return idx


def render_run(run_dir: str | Path, *, frames: int = 8, size: tuple[int, int] = (320, 240),
               every: int | None = None, strip_height: int | None = None, learner: str | None = None) -> dict:
    """Render a finished run into ``<run_dir>/render/``: clip.gif, strip.png (``frames`` frames)
    and render.json (written last, with the two files' checksums); returns render.json's content.
    ``learner``: see :func:`learner_name`."""
    run_dir = Path(run_dir)
    ep = play(run_dir, size=size, every=every, learner=learner)
    info = read_json(run_dir / "run.json")
    folder = run_dir / integrity.RENDER_DIR
    fps = ep.render_fps / ep.every
    stride, ms = write_clip(ep.frames, folder / CLIP, fps)
    shown = write_strip(ep.frames, folder / STRIP, frames, strip_height)
    versions = provenance()
    versions["packages"]["pillow"] = metadata.version("pillow")
    acted = ({"policy_sha256": integrity.sha256(run_dir / "policy.pt")} if ep.source == "policy" else
             {"checkpoint_sha256": integrity.sha256(run_dir / "ckpt" / checkpoint.LAST)})
    episode = {"seed": ep.seed, "return": ep.ret, "steps": ep.steps, "deterministic": True}
    if ep.distance is not None:
        episode["distance"] = ep.distance
    record = {
        "run": RunPath.parse(run_dir).name, "spec_hash": info["spec_hash"], "env_steps": info["env_steps"],
        **acted, "env_id": ep.env_id, "episode": episode,
        "frames": {"size": [int(ep.frames[0].shape[1]), int(ep.frames[0].shape[0])], "every": ep.every,
                   "count": len(ep.frames), "strip": shown, "clip_stride": stride, "clip_ms_per_frame": ms},
        "render_seconds": round(ep.render_seconds, 3),
        "frames_per_s": round(len(ep.frames) / ep.render_seconds, 3) if ep.render_seconds > 0 else None,
        "mujoco_gl": os.environ.get("MUJOCO_GL"), "made": now(), "provenance": versions,
        "files": {name: integrity.sha256(folder / name) for name in (CLIP, STRIP)},
    }
    write_json(folder / integrity.RENDER_INFO, record)
    return record

