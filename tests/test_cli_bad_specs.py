"""Issue 24, probes 6 and 7: inputs that raised tracebacks now get a message naming the file, through
the CLI's entry point (acbook.cli.main, in this process): a binary spec file, `render` of a CartPole run, and a YAML
nested 5,000 levels deep in specs/, which `validate` refuses by name while `stale` skips it (named)
and every other spec in the folder still validates and runs."""

import subprocess
from pathlib import Path

from acbook.experiments.run import run_seed

from inproc import run_cli
from test_runner import smoke, write_spec


def acbook(*args, cwd: Path) -> subprocess.CompletedProcess:
    """``acbook ARGS`` in the project ``cwd``, through the CLI's entry point in this process."""
    return run_cli(*args, cwd=cwd, env={"ACBOOK_ROOT": str(cwd)})


def clean(p: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in p.stderr, p.stderr
    return p.stderr


def test_a_binary_spec_file_is_named(tmp_path):
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "bin.yaml").write_bytes(bytes(range(256)) * 4)
    for command in (["validate"], ["run", "--no-progress"], ["sweep"], ["verify"]):
        p = acbook(command[0], "specs/bin.yaml", *command[1:], cwd=tmp_path)
        assert p.returncode == 1, (command, p.stderr)   # before: a UnicodeDecodeError traceback
        assert clean(p) == ("1 error in specs/bin.yaml:\n  <top level>: not a text file: byte 0x80 at offset 128 "
                            "is not UTF-8; a spec is YAML text\n"), command


def test_a_yaml_nested_5000_levels_deep_breaks_only_itself(tmp_path):
    spec = write_spec(tmp_path)
    deep = tmp_path / "specs" / "deep.yaml"
    deep.write_text("id: deep\nenv: " + "[" * 5000 + "]" * 5000 + "\n")
    p = acbook("validate", deep.relative_to(tmp_path), spec.relative_to(tmp_path), cwd=tmp_path)
    assert p.returncode == 1          # before: "maximum recursion depth exceeded" for every spec, no file named
    assert clean(p) == ("1 error in specs/deep.yaml:\n  <top level>: the YAML is nested more than 50 levels deep "
                        "(at line 2, column 55); a spec is a few levels deep\n")
    assert p.stdout.startswith("ok  specs/fake-test.yaml: 3 profiles")

    p = acbook("run", "specs/fake-test.yaml", "--seed", "0", "--no-progress", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("finished ")

    p = acbook("stale", "--root", tmp_path, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert clean(p) == ("skipped   specs/deep.yaml: not a valid spec (the YAML is nested more than 50 levels deep "
                        "(at line 2, column 55); a spec is a few levels deep)\n")
    assert p.stdout == "all committed results match their specs\n"


def test_render_of_a_cartpole_run_is_one_line(tmp_path):
    write_spec(tmp_path)
    assert run_seed(smoke(), 0, profile="smoke", results=tmp_path / "results", progress=False).status == "finished"
    p = acbook("render", "specs/fake-test.yaml", "--profile", "smoke", cwd=tmp_path)
    assert p.returncode == 1          # before: TypeError: CartPoleEnv.__init__() got an unexpected keyword 'width'
    assert clean(p) == ("acbook: specs/fake-test.yaml: env.id: CartPole-v1 draws its frames at its own size (it "
                        "takes no width and height), and acbook render draws only envs that take a frame size, "
                        "such as the MuJoCo ones\n")
    assert not (tmp_path / "results" / "fake-test" / "smoke" / "baseline" / "seed=0" / "render").exists()
