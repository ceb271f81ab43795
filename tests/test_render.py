"""acbook.render and `acbook render`: one deterministic episode of a finished run, drawn offscreen.

A real PPO smoke run on Hopper-v5 (512 steps) is made once; its episode is rendered at a small size
and compared with an independent replay of the same policy in a plain, non-rendering gymnasium env.
Where no offscreen GL context can be made (no EGL), the rendering tests are skipped with the cause.
The tests that draw frames are marked slow (`make test-all`); the checks around them stay in `make test`.
"""

import shutil
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from PIL import Image

from acbook import policy, render
from acbook.book.display import rendering
from acbook.cli import main
from acbook.experiments.run import checkpoint
from acbook.experiments.run import run_seed
from acbook.experiments.spec import load_spec, resolve
from acbook.experiments.stats import load_runs
from acbook.experiments.store import read_json, integrity
from acbook.experiments.store.staleness import stale_results

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "ppo-hopper.yaml"
SIZE = (64, 48)   # width, height


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A project root with specs/ppo-hopper.yaml and one finished smoke seed under results/."""
    root = tmp_path_factory.mktemp("render_project")
    (root / "specs").mkdir()
    shutil.copy(SPEC, root / "specs" / SPEC.name)
    torch.set_num_threads(1)
    spec = resolve(load_spec(SPEC), "smoke")
    r = run_seed(spec, 0, profile="smoke", results=root / "results", progress=False)
    assert r.status == "finished"
    return root, Path(r.run_dir)


def _or_skip(call):
    try:
        return call()
    except render.RenderUnavailable as e:
        pytest.skip(f"no offscreen rendering here: {e}")


def _replay(run_dir: Path, seed: int) -> tuple[float, int]:
    """The final policy's mode in a plain gymnasium Hopper-v5, observations normalized by hand with
    the checkpoint's statistics (then clipped at 10), rewards summed in a loop."""
    from acbook.envs import normalization
    from acbook.nets import ActorCriticNet

    spec = resolve(load_spec(SPEC), "smoke")
    state = checkpoint.load(run_dir / "ckpt")["learner"]
    obs_rms, _ = normalization(state["loop"]["env"])
    env = gym.make("Hopper-v5")
    net = ActorCriticNet.from_spec(env.observation_space, env.action_space, spec.network)
    net.load_state_dict(state["net"])
    o, _ = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        x = np.clip((o - obs_rms.mean) / np.sqrt(obs_rms.var + 1e-8), -10.0, 10.0)
        with torch.no_grad():
            a = net.dist(torch.as_tensor(x[None], dtype=torch.float32)).deterministic()[0].numpy()
        o, r, te, tr, _ = env.step(np.clip(a, env.action_space.low, env.action_space.high))
        total, steps, done = total + float(r), steps + 1, te or tr
    env.close()
    return total, steps


@pytest.mark.slow
def test_play_draws_frames_of_the_episode_an_independent_replay_gives(project):
    _, run_dir = project
    ep = _or_skip(lambda: render.play(run_dir, size=SIZE, every=5))
    assert all(f.shape == (SIZE[1], SIZE[0], 3) and f.dtype == np.uint8 for f in ep.frames)
    assert len(ep.frames) == 1 + ep.steps // 5 + (ep.steps % 5 != 0)   # reset, every 5th step, the last
    assert len({f.tobytes() for f in ep.frames}) > 1                  # the hopper moves
    ret, steps = _replay(run_dir, ep.seed)
    assert ep.steps == steps
    assert ep.ret == pytest.approx(ret, rel=1e-12, abs=1e-12)


@pytest.mark.slow
def test_render_run_writes_small_files_that_verify_and_stale_accept(project):
    root, run_dir = project
    rec = _or_skip(lambda: render.render_run(run_dir, frames=4, size=SIZE, every=5))
    folder = run_dir / "render"
    strip, clip = Image.open(folder / "strip.png"), Image.open(folder / "clip.gif")
    assert strip.size == (4 * SIZE[0] + 3 * 4, SIZE[1])    # 4 frames, 4-pixel gaps
    assert clip.n_frames == rec["frames"]["count"] and clip.size == SIZE
    assert (folder / "strip.png").stat().st_size < 300_000 and (folder / "clip.gif").stat().st_size < 2_000_000
    info = read_json(run_dir / "run.json")
    assert read_json(folder / "render.json") == rec
    assert rec["spec_hash"] == info["spec_hash"] and rec["env_steps"] == info["env_steps"] == 512
    assert rec["policy_sha256"] == integrity.sha256(run_dir / "policy.pt")   # it acted from the policy file
    assert rec["provenance"]["packages"]["mujoco"] and rec["frames"]["size"] == list(SIZE)
    # the run itself is untouched: checksums, staleness, a rerun skips it
    assert integrity.damage(run_dir, info) is None and integrity.render_damage(run_dir, info) is None
    assert stale_results(root, tracked_only=False) == []
    assert list(load_runs("ppo-hopper", "smoke", root / "results")["baseline"]) == [0]
    spec = resolve(load_spec(SPEC), "smoke")
    assert run_seed(spec, 0, profile="smoke", results=root / "results", progress=False).status == "skipped"
    shown = rendering("ppo-hopper", "smoke", results=root / "results")
    assert "data:image/png;base64," in shown.data and "data:image/gif;base64," in shown.data
    assert shown.record == rec


@pytest.mark.slow
def test_a_changed_picture_is_stale_and_shown_as_a_note(project, tmp_path):
    root, run_dir = project
    if not (run_dir / "render" / "render.json").is_file():
        _or_skip(lambda: render.render_run(run_dir, frames=4, size=SIZE, every=5))
    copy = tmp_path / "results" / "ppo-hopper" / "smoke" / "baseline" / "seed=0"
    shutil.copytree(root / "specs", tmp_path / "specs")
    shutil.copytree(run_dir, copy)
    (copy / "render" / "strip.png").write_bytes(b"not a png")
    [(where, why)] = stale_results(tmp_path, tracked_only=False)
    assert where.endswith("seed=0") and "strip.png changed after it was rendered" in why
    assert "acbook render specs/ppo-hopper.yaml --profile smoke --variant baseline --seed 0" in why
    note = rendering("ppo-hopper", "smoke", results=tmp_path / "results")
    assert note.record is None and "strip.png changed" in note.data


@pytest.mark.slow
def test_verify_reruns_a_rendered_seed_as_any_other(project, tmp_path):
    from acbook.experiments.store.verify import verify_seed

    root, run_dir = project
    if not (run_dir / "render" / "render.json").is_file():
        _or_skip(lambda: render.render_run(run_dir, frames=4, size=SIZE, every=5))
    v = verify_seed(load_spec(SPEC), "smoke", "baseline", 0, root / "results", tmp_path)
    assert v.same, v.detail
    assert (run_dir / "render" / "render.json").is_file()


def test_the_book_helper_notes_a_missing_rendering(tmp_path):
    note = rendering("ppo-hopper", "short", seed=3, results=tmp_path)
    assert note.record is None
    assert note.data == ("*Note: no rendering committed for `ppo-hopper/short/baseline/seed=3`; `acbook render "
                         "specs/ppo-hopper.yaml --profile short --variant baseline --seed 3` makes one.*")


def test_cli_refuses_an_unfinished_run_and_a_missing_checkpoint(tmp_path, project, capsys):
    spec = resolve(load_spec(SPEC), "smoke")
    r = run_seed(spec, 0, profile="smoke", results=tmp_path / "a", progress=False, stop_at=256)
    assert r.status == "interrupted"
    args = ["render", str(SPEC), "--profile", "smoke", "--size", "64x48"]
    assert main([*args, "--results", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert f"{r.run_dir}/run.json: the run is 'interrupted', not finished" in err
    assert "`acbook run specs/ppo-hopper.yaml --profile smoke --variant baseline --seed 0" in err
    assert not (Path(r.run_dir) / "render").exists()

    _, run_dir = project
    copy = _without_policy_file(run_dir, tmp_path / "b" / "ppo-hopper" / "smoke" / "baseline" / "seed=0")
    shutil.rmtree(copy / "ckpt")
    assert main([*args, "--results", str(tmp_path / "b")]) == 1
    err = capsys.readouterr().err
    assert f"{copy}/ckpt/last.pt is missing (checkpoints stay out of git)" in err
    assert "acbook run specs/ppo-hopper.yaml --profile smoke --variant baseline --seed 0" in err


def _without_policy_file(run_dir: Path, copy: Path) -> Path:
    """A copy of a finished seed as seeds made before policy files are: no policy.pt, and none in
    run.json's checksums (the committed short runs are such seeds)."""
    import json

    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("render", "policy.pt"))
    info = read_json(copy / "run.json")
    del info["checksums"]["policy.pt"]
    (copy / "run.json").write_text(json.dumps(info, indent=2))
    return copy


@pytest.mark.slow
def test_a_seed_with_a_policy_file_renders_from_it_alone(project, tmp_path):
    """No checkpoint needed: the episode drawn from policy.pt is the one the rebuilt learner gives."""
    _, run_dir = project
    alone = tmp_path / "alone" / "ppo-hopper" / "smoke" / "baseline" / "seed=0"
    shutil.copytree(run_dir, alone, ignore=shutil.ignore_patterns("render", "ckpt"))
    ep = _or_skip(lambda: render.play(alone, size=SIZE, every=5))
    old = _or_skip(lambda: render.play(_without_policy_file(run_dir, tmp_path / "old" / "seed=0"), size=SIZE, every=5))
    assert (ep.source, old.source) == ("policy", "checkpoint")
    assert (ep.steps, ep.ret, ep.distance) == (old.steps, old.ret, old.distance)
    assert ep.distance is not None and ep.distance != 0.0
    ret, steps = _replay(run_dir, ep.seed)
    assert (ep.steps, ep.ret) == (steps, pytest.approx(ret, rel=1e-12, abs=1e-12))
    rec = render.render_run(alone, frames=3, size=SIZE, every=5)
    assert rec["policy_sha256"] == integrity.sha256(alone / "policy.pt") and "checkpoint_sha256" not in rec
    assert rec["episode"]["distance"] == ep.distance


def test_a_policy_file_outside_the_checksums_is_refused(project, tmp_path):
    _, run_dir = project
    copy = _without_policy_file(run_dir, tmp_path / "seed=0")
    shutil.copy(run_dir / "policy.pt", copy / "policy.pt")   # planted after the run was checksummed
    with pytest.raises(render.DamagedFile, match=r"policy\.pt is not among the files .*run\.json checksums"):
        render.final_policy(copy)


@pytest.mark.slow
def test_cli_writes_the_pictures(tmp_path, project, capsys):
    _, run_dir = project
    copy = tmp_path / "ppo-hopper" / "smoke" / "baseline" / "seed=0"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("render"))
    code = main(["render", str(SPEC), "--profile", "smoke", "--size", "64x48", "--frames", "3", "--every", "10",
                 "--results", str(tmp_path)])
    out, err = capsys.readouterr()
    if code == 1 and "offscreen renderer failed" in err:
        pytest.skip(f"no offscreen rendering here: {err}")
    assert code == 0, err
    assert out.startswith(f"rendered  {copy / 'render'}: return ")
    assert sorted(p.name for p in (copy / "render").iterdir()) == ["clip.gif", "render.json", "strip.png"]
    assert Image.open(copy / "render" / "strip.png").size == (3 * 64 + 2 * 4, 48)


def test_a_render_error_names_the_cause():
    class NoGL:
        def render(self):
            raise ImportError("Cannot initialize a EGL device display")

    with pytest.raises(render.RenderUnavailable, match=r"MUJOCO_GL=.*Cannot initialize a EGL device display.*libegl1"):
        render._frame(NoGL())


def test_a_missing_gl_backend_is_named_before_anything_runs(project, monkeypatch, capsys):
    """With no MUJOCO_GL and no libEGL the command stops at once, naming both (a real run dir)."""
    root, _ = project
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(render, "EGL", None)
    code = main(["render", str(SPEC), "--profile", "smoke", "--results", str(root / "results")])
    assert code == 1
    err = capsys.readouterr().err
    assert "no libEGL found and MUJOCO_GL is unset; headless rendering needs EGL (Debian: libegl1" in err


@pytest.mark.parametrize("name", ["clip.gif", "strip.png", "render.json"])
def test_gitignore_keeps_the_pictures(name):
    path = f"results/ppo-hopper/short/baseline/seed=0/render/{name}"
    out = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "--no-index", "-q", path])
    if out.returncode == 128:
        pytest.skip("not a git checkout")
    assert out.returncode == 1, f"{path} is git-ignored"


def test_strip_indices_spread_from_first_to_last():
    assert render.strip_indices(13, 4) == [0, 4, 8, 12]
    assert render.strip_indices(3, 8) == [0, 1, 2]


def _replay_with(pi, spec, seed: int) -> tuple[float, int]:
    """The policy file's deterministic actions in a plain gymnasium env (no acbook wrappers):
    observations normalized by hand with the file's statistics, actions clipped to the box,
    rewards summed in a loop."""
    rms = pi.obs_rms   # None: the spec does not normalize
    c = spec.env.clip_obs
    env = gym.make(spec.env.id, max_episode_steps=spec.env.max_episode_steps)
    o, _ = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        x = o if rms is None else (o - rms["mean"].numpy()) / np.sqrt(rms["var"].numpy() + 1e-8)
        x = x if c is None or rms is None else np.clip(x, -c, c)
        a = np.clip(pi.act(x[None].astype(np.float32))[0], env.action_space.low, env.action_space.high)
        o, r, te, tr, _ = env.step(a)
        total, steps, done = total + float(r), steps + 1, te or tr
    env.close()
    return total, steps


@pytest.mark.slow
@pytest.mark.parametrize("spec_name", ["sac-humanoid", "ppo-humanoid"])   # a replay buffer; an EnvPool run
def test_humanoid_runs_render_as_they_replay(spec_name, tmp_path):
    torch.set_num_threads(1)
    path = ROOT / "specs" / f"{spec_name}.yaml"
    spec = resolve(load_spec(path), "smoke")
    if spec.env.backend == "envpool":
        pytest.importorskip("envpool")
    r = run_seed(spec, 0, profile="smoke", results=tmp_path, progress=False)
    assert r.status == "finished"
    ep = _or_skip(lambda: render.play(r.run_dir, size=SIZE, every=4))
    assert ep.env_id == "Humanoid-v5" and ep.frames[0].shape == (SIZE[1], SIZE[0], 3) and ep.source == "policy"
    ret, steps = _replay_with(policy.load(Path(r.run_dir) / policy.FILE), spec, ep.seed)
    assert (ep.ret, ep.steps) == (pytest.approx(ret, rel=1e-12, abs=1e-12), steps)


@pytest.mark.slow
def test_the_camera_follows_the_walker():
    from acbook.envs import make_vector_env
    from types import SimpleNamespace as NS

    env = make_vector_env(NS(id="Hopper-v5", num_envs=1, vectorization="sync", normalize_obs=False,
                             normalize_reward=False, max_episode_steps=None), 0,
                          make_kwargs={"render_mode": "rgb_array", "width": 64, "height": 48})
    render._follow(env)
    env.reset(seed=0)
    _or_skip(lambda: render._frame(env))
    cam = env.unwrapped.envs[0].unwrapped.mujoco_renderer.viewer.cam
    data = env.unwrapped.envs[0].unwrapped.data
    import mujoco
    assert cam.type == mujoco.mjtCamera.mjCAMERA_TRACKING and cam.trackbodyid == 2   # the torso
    data.qpos[0] += 5.0                                   # move the hopper 5 m forward
    mujoco.mj_forward(env.unwrapped.envs[0].unwrapped.model, data)
    render._frame(env)
    assert cam.lookat[0] == pytest.approx(data.xpos[2][0], abs=0.5)   # the camera went with it
    env.close()
