"""Spec loading, validation messages, profile/variant resolution and the content hash."""

import copy
import textwrap

import pytest
import yaml

from acbook.experiments.spec import SpecError, load_spec, parse_spec, resolve, resolve_all

GOOD = {
    "id": "breakit-cartpole",
    "description": "Break-It Lab",
    "env": {"id": "CartPole-v1", "num_envs": 8, "vectorization": "sync"},
    "algo": {"name": "actor_critic", "gamma": 0.99, "rollout_steps": 5, "nstep": 5, "advantage": "td",
             "actor_lr": 0.001, "critic_lr": 0.003},
    "network": {"hidden": [64, 64], "activation": "tanh"},
    "train": {"total_steps": 100000, "checkpoint_every": 50, "log_every": 10},
    "eval": {"every_steps": 10000, "episodes": 5, "deterministic": True},
    "seeds": [0, 1, 2, 3, 4],
    "profiles": {"smoke": {"train.total_steps": 2000, "seeds": [0, 1], "eval.episodes": 2},
                 "short": {"train.total_steps": 100000}, "full": {"train.total_steps": 1000000}},
    "variants": {"no_baseline": {"algo.use_baseline": False}, "slow_critic": {"algo.critic_lr": 0.0001},
                 "aggressive_actor": {"algo.actor_lr": 0.01}},
}


def mutate(path: str, value=None, delete: bool = False) -> str:
    """GOOD with one dotted path set (or deleted), as YAML text."""
    d = copy.deepcopy(GOOD)
    *parents, last = path.split("/")
    node = d
    for p in parents:
        node = node[p]
    if delete:
        del node[last]
    else:
        node[last] = value
    return yaml.safe_dump(d, sort_keys=False)


def with_text(old: str, new: str) -> str:
    text = yaml.safe_dump(GOOD, sort_keys=False)
    assert old in text
    return text.replace(old, new, 1)


# (yaml text, expected dotted path, expected message fragment)
BAD = [
    pytest.param(mutate("algo/gama", 0.9), "algo.gama", "unknown key 'gama' (did you mean 'gamma'?)", id="typo-key"),
    pytest.param(mutate("env/num_env", 4), "env.num_env", "did you mean 'num_envs'?", id="typo-env-key"),
    pytest.param(mutate("trian", {}), "trian", "did you mean 'train'?", id="typo-section"),
    pytest.param(mutate("algo/gamma", 1.5), "algo.gamma", "must be <= 1, got 1.5", id="gamma>1"),
    pytest.param(mutate("algo/lam", -0.1), "algo.lam", "must be >= 0", id="lam<0"),
    pytest.param(mutate("algo/actor_lr", -0.001), "algo.actor_lr", "must be > 0, got -0.001", id="negative-lr"),
    pytest.param(mutate("algo/critic_lr", 0), "algo.critic_lr", "must be > 0, got 0", id="zero-lr"),
    pytest.param(mutate("algo/rollout_steps", 0), "algo.rollout_steps", "must be > 0", id="zero-rollout"),
    pytest.param(mutate("algo/nstep", 2.5), "algo.nstep", "expected an integer, got 2.5", id="float-nstep"),
    pytest.param(mutate("algo/advantage", "mc"), "algo.advantage", "must be one of 'td' or 'gae'", id="advantage"),
    pytest.param(mutate("algo/use_baseline", "yes"), "algo.use_baseline", "expected true or false, got 'yes'", id="bool-str"),
    pytest.param(mutate("algo/max_grad_norm", -1), "algo.max_grad_norm", "must be > 0", id="grad-norm"),
    pytest.param(mutate("algo/entropy_coef", -0.01), "algo.entropy_coef", "must be >= 0", id="entropy"),
    pytest.param(mutate("algo/name", "ppo2"), "algo", "unknown algorithm 'ppo2'; known: actor_critic", id="algo-name"),
    pytest.param(mutate("algo/name", delete=True), "algo", "algo.name is missing; known algorithms: actor_critic", id="algo-no-name"),
    pytest.param(mutate("env/id", "CartPol-v1"), "env.id",
                 "unknown environment id 'CartPol-v1' (did you mean 'CartPole-v1'?)", id="env-typo"),
    pytest.param(mutate("env/num_envs", 0), "env.num_envs", "must be > 0, got 0", id="num-envs"),
    pytest.param(mutate("env/num_envs", True), "env.num_envs", "expected an integer, got true", id="num-envs-bool"),
    pytest.param(mutate("env/vectorization", "threads"), "env.vectorization", "must be one of 'sync'", id="vec"),
    pytest.param(mutate("env", "CartPole-v1"), "env", "expected a mapping, got 'CartPole-v1'", id="env-not-mapping"),
    pytest.param(mutate("network/activation", "gelu"), "network.activation", "must be one of 'tanh' or 'relu'", id="act"),
    pytest.param(mutate("network/hidden", []), "network.hidden", "at least 1 item", id="hidden-empty"),
    pytest.param(mutate("network/hidden", [64, -1]), "network.hidden.1", "must be > 0", id="hidden-neg"),
    pytest.param(mutate("train/total_steps", delete=True), "train.total_steps", "required key missing", id="missing"),
    pytest.param(mutate("train/total_steps", "1e-3"), "train.total_steps",
                 "expected an integer, got the string '1e-3'", id="yaml-1e-3-int"),
    pytest.param(mutate("train/total_steps", "lots"), "train.total_steps", "expected an integer, got 'lots'", id="str-int"),
    pytest.param(mutate("eval/episodes", 0), "eval.episodes", "must be > 0", id="eval-episodes"),
    pytest.param(mutate("seeds", []), "seeds", "at least 1 item", id="no-seeds"),
    pytest.param(mutate("seeds", [0, 1, 1]), "seeds", "seeds must be unique; repeated: 1", id="dup-seeds"),
    pytest.param(mutate("seeds", [-1]), "seeds.0", "must be >= 0", id="neg-seed"),
    pytest.param(mutate("id", "Break It"), "id", "lowercase letters, digits and '-'", id="bad-id"),
    pytest.param(mutate("id", delete=True), "id", "required key missing", id="no-id"),
    pytest.param(mutate("profiles", {"smoke": {}}), "profiles", "missing required profile(s): short, full", id="profiles"),
    pytest.param(mutate("profiles/short", [1]), "profiles.short", "expected a mapping", id="profile-not-mapping"),
    pytest.param(mutate("variants/baseline", {}), "variants", "'baseline' is implicit", id="baseline-variant"),
    pytest.param(mutate("variants/v", {"algo.gama": 0.5}), "variants.v.algo.gama",
                 "unknown key 'algo.gama' (did you mean 'algo.gamma'?)", id="override-typo"),
    pytest.param(mutate("profiles/smoke", {"train.steps": 10}), "profiles.smoke.train.steps",
                 "did you mean 'train.total_steps'?", id="override-typo-profile"),
    pytest.param(mutate("variants/v", {"id": "other"}), "variants.v.id", "'id' cannot be overridden", id="override-id"),
    pytest.param(mutate("variants/v", {"env.id.x": 1}), "variants.v.env.id.x", "'env.id' is a value, not a section",
                 id="override-through-value"),
    pytest.param(mutate("report", "book/ch8.py"), "report", "jupytext .md or an .ipynb", id="report-kind"),
    pytest.param(mutate("variants/Slow", {}), "variants.Slow", "names are lowercase letters", id="variant-name"),
    pytest.param("", "", "the file is empty", id="empty"),
    pytest.param("- id: x\n", "", "the top level must be a mapping", id="top-list"),
    pytest.param("just text\n", "", "the top level must be a mapping of sections", id="top-scalar"),
    pytest.param(with_text("id: breakit-cartpole\n", "id: breakit-cartpole\nid: again\n"), "",
                 "duplicate key 'id'", id="duplicate-key"),
    pytest.param("id: [unclosed\n", "", "YAML syntax error at line", id="syntax"),
    # non-finite numbers pass YAML (.inf, .nan, 1e999) but not JSON: refused before a run starts
    pytest.param(with_text("actor_lr: 0.001", "actor_lr: .inf"), "algo.actor_lr", "must be a finite number, got inf",
                 id="inf-actor-lr"),
    pytest.param(mutate("algo/entropy_coef", float("inf")), "algo.entropy_coef", "must be a finite number",
                 id="inf-entropy"),
    pytest.param(mutate("algo/max_grad_norm", float("nan")), "algo.max_grad_norm", "must be a finite number",
                 id="nan-grad-norm"),
    pytest.param(mutate("network/log_std_init", float("-inf")), "network.log_std_init", "must be a finite number",
                 id="inf-log-std"),
    pytest.param(mutate("algo/critic_lr", "1e999"), "algo.critic_lr", "must be a finite number", id="1e999"),
    # seeds are unsigned 32-bit for numpy and torch
    pytest.param(mutate("seeds", [2**32]), "seeds.0", "must be <= 4294967295, got 4294967296", id="seed-2^32"),
    pytest.param(mutate("seeds", ["1e20"]), "seeds.0", "must be <= 4294967295", id="seed-1e20"),
    # names become folder names: the filesystem's limit, and no folder the results tree uses itself
    pytest.param(mutate("variants/" + "v" * 256, {}), "variants." + "v" * 256, "longer than the 255 characters", id="long-variant"),
    pytest.param(mutate("id", "x" * 256), "id", "longer than the 255 characters", id="long-id"),
    pytest.param(mutate("variants/report", {}), "variants", "variant name 'report' is reserved", id="variant-report"),
    pytest.param(mutate("variants/ckpt", {}), "variants", "variant name 'ckpt' is reserved", id="variant-ckpt"),
    pytest.param(mutate("profiles/report", {}), "profiles", "profile name 'report' is reserved", id="profile-report"),
]


@pytest.mark.parametrize("text, path, fragment", BAD)
def test_bad_spec_is_reported_with_path_and_reason(text, path, fragment):
    with pytest.raises(SpecError) as info:
        parse_spec(text, "bad.yaml")
    errors = info.value.errors
    assert (path, fragment) in [(p, fragment) for p, m in errors if fragment in m], errors
    assert "pydantic" not in str(info.value) and "errors.pydantic.dev" not in str(info.value)


def test_bad_spec_table_has_at_least_twenty_cases():
    assert len(BAD) >= 20


def test_all_errors_reported_at_once():
    d = copy.deepcopy(GOOD)
    d["algo"]["gamma"] = 2
    d["algo"]["actor_lr"] = -1
    d["env"]["id"] = "Nope-v0"
    with pytest.raises(SpecError) as info:
        parse_spec(yaml.safe_dump(d))
    paths = [p for p, _ in info.value.errors]
    assert paths == ["env.id", "algo.gamma", "algo.actor_lr"]
    text = str(info.value)
    assert text.startswith("3 errors")
    assert "algo.gamma: must be <= 1, got 2" in text


def test_override_value_errors_name_the_variant():
    sf = parse_spec(mutate("variants/bad", {"algo.gamma": 1.2}))
    with pytest.raises(SpecError) as info:
        resolve(sf, "smoke", "bad")
    assert info.value.errors == [("variants.bad.algo.gamma", "must be <= 1, got 1.2")]
    with pytest.raises(SpecError):   # validate-every-combination sees it too
        resolve_all(sf)


def test_unknown_profile_and_variant_list_the_valid_ones():
    sf = parse_spec(yaml.safe_dump(GOOD, sort_keys=False))
    with pytest.raises(SpecError) as info:
        resolve(sf, "shrot", "nobase")
    msgs = dict(info.value.errors)
    assert msgs["profile"] == "unknown profile 'shrot' (did you mean 'short'?); valid: smoke, short, full"
    assert msgs["variant"] == "unknown variant 'nobase' (did you mean 'no_baseline'?); valid: baseline, no_baseline, slow_critic, aggressive_actor"


@pytest.mark.parametrize("text, expected", [("1e5", 100000), ("1.0e+5", 100000), ("2.5e3", 2500), ("100_000", 100000)])
def test_yaml_exponent_strings_are_numbers(text, expected):
    # PyYAML (YAML 1.1) reads 1e5 as the string '1e5'; numeric fields convert such strings.
    raw = with_text("total_steps: 100000", f"total_steps: {text}")
    assert yaml.safe_load(raw)["train"]["total_steps"] in (text, expected)
    spec = parse_spec(raw)
    assert spec.train.total_steps == expected and type(spec.train.total_steps) is int


def test_yaml_exponent_lr_string_becomes_float():
    spec = resolve(parse_spec(with_text("actor_lr: 0.001", "actor_lr: 3e-4")), "short")
    assert spec.algo.actor_lr == 0.0003 and type(spec.algo.actor_lr) is float


def test_profile_then_variant_resolution():
    d = copy.deepcopy(GOOD)
    d["variants"]["both"] = {"algo.actor_lr": 0.05, "eval.episodes": 7}
    sf = parse_spec(yaml.safe_dump(d))
    smoke = resolve(sf, "smoke", "both")
    assert smoke.train.total_steps == 2000 and smoke.seeds == [0, 1]
    assert smoke.eval.episodes == 7            # the variant is applied after the profile
    assert smoke.algo.actor_lr == 0.05 and smoke.algo.critic_lr == 0.003
    assert resolve(sf, "full").train.total_steps == 1000000
    assert resolve(sf).train.total_steps == 2000          # smoke, baseline by default
    assert resolve(sf, "short", "no_baseline").algo.use_baseline is False
    assert len(resolve_all(sf)) == 3 * 5   # profiles x (baseline + 4 variants)


def test_override_may_set_a_field_the_base_left_at_its_default():
    sf = parse_spec(mutate("variants/capped", {"env.max_episode_steps": 200, "algo.lam": 0.9}))
    spec = resolve(sf, "short", "capped")
    assert spec.env.max_episode_steps == 200 and spec.algo.lam == 0.9


def test_round_trip_through_resolved_yaml(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    spec = resolve(load_spec(path), "short", "slow_critic")
    again = parse_spec(spec.to_yaml().replace("seeds:", "profiles: {smoke: {}, short: {}, full: {}}\nseeds:", 1))
    assert resolve(again, "short") == spec
    assert resolve(again, "short").content_hash() == spec.content_hash()


def test_content_hash_is_stable_and_sensitive():
    a = resolve(parse_spec(yaml.safe_dump(GOOD)), "short")
    # same content written differently: key order, defaults spelled out, 1e5 as a string
    d = copy.deepcopy(GOOD)
    d = {k: d[k] for k in reversed(list(d))}
    d["algo"]["lam"] = 0.95
    d["train"]["total_steps"] = "1e5"
    b = resolve(parse_spec(yaml.safe_dump(d)), "short")
    assert a.content_hash() == b.content_hash()
    assert len(a.content_hash()) == 64
    # prose and the seed list do not change what one seed's run is
    assert resolve(parse_spec(mutate("description", "other words")), "short").content_hash() == a.content_hash()
    assert resolve(parse_spec(mutate("seeds", [0, 1, 2, 3, 4, 5, 6])), "short").content_hash() == a.content_hash()
    # anything that shapes a run does
    assert resolve(parse_spec(yaml.safe_dump(GOOD)), "short", "slow_critic").content_hash() != a.content_hash()
    assert resolve(parse_spec(mutate("eval/episodes", 6)), "short").content_hash() != a.content_hash()


def test_content_hash_is_sha256_of_canonical_json():
    import hashlib
    import json

    spec = resolve(parse_spec(yaml.safe_dump(GOOD)), "short")
    data = yaml.safe_load(spec.to_yaml())      # an independent route to the same content
    del data["description"], data["seeds"]
    # at the values runs had before these keys: left out
    assert (data["train"].pop("device"), data["train"].pop("threads")) == ("cpu", 1)
    assert (data["env"].pop("backend"), data["env"].pop("threads")) == ("gymnasium", 2)
    assert (data["env"].pop("clip_obs"), data["env"].pop("clip_reward")) == (None, None)
    assert data["train"].pop("warm_start") is None
    canon = json.dumps(data, sort_keys=True, separators=(",", ":"))
    assert spec.content_hash() == hashlib.sha256(canon.encode()).hexdigest()


def test_spec_is_frozen():
    spec = resolve(parse_spec(yaml.safe_dump(GOOD)), "short")
    with pytest.raises(Exception):
        spec.algo.gamma = 0.5


def test_missing_file():
    with pytest.raises(SpecError, match="no such spec file"):
        load_spec("/nonexistent/spec.yaml")


def test_error_text_lists_every_error_with_its_path():
    text = textwrap.dedent("""\
        id: x
        env: {id: CartPole-v1, num_envs: -2}
        algo: {name: actor_critic, gamma: 3}
        train: {total_steps: 10}
        seeds: [0]
        profiles: {smoke: {}, short: {}, full: {}}
        """)
    with pytest.raises(SpecError) as info:
        parse_spec(text, "specs/x.yaml")
    assert str(info.value).splitlines() == [
        "2 errors in specs/x.yaml:",
        "  env.num_envs: must be > 0, got -2",
        "  algo.gamma: must be <= 1, got 3",
    ]


def test_a_non_finite_override_is_refused_by_validate():
    sf = parse_spec(mutate("variants/v", {"algo.actor_lr": float("inf")}), "bad.yaml")
    with pytest.raises(SpecError) as info:
        resolve_all(sf)
    assert ("variants.v.algo.actor_lr", "must be a finite number, got inf") in info.value.errors


def test_keys_added_later_leave_the_hash_alone_at_their_migration_default():
    from acbook.experiments.spec import MIGRATIONS

    base = resolve(parse_spec(yaml.safe_dump(GOOD)), "short")
    assert any((m.section, m.key, m.default) == ("train", "device", "cpu") for m in MIGRATIONS)
    same = base.model_copy(update={"train": base.train.model_copy(update={"device": "cpu"})})
    other = base.model_copy(update={"train": base.train.model_copy(update={"device": "cuda"})})
    assert same.content_hash() == base.content_hash() != other.content_hash()


def test_the_hash_is_that_of_the_spec_as_first_written():
    """Hashed by hand, the way specs were before any migration's key existed: the canonical JSON
    without the migrated keys (all at their defaults here) equals `content_hash`."""
    import hashlib
    import json

    from acbook.experiments.spec import MIGRATIONS, SCHEMA_VERSION

    assert [m.version for m in MIGRATIONS] == list(range(2, SCHEMA_VERSION + 1))
    spec = resolve(parse_spec(yaml.safe_dump(GOOD)), "short")
    data = spec.model_dump(mode="json", exclude={"description", "seeds"})
    for m in MIGRATIONS:
        if m.key in data[m.section]:
            assert data[m.section][m.key] == m.default, (m.section, m.key)
            del data[m.section][m.key]
    canon = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert spec.content_hash() == hashlib.sha256(canon.encode()).hexdigest()


def test_a_bad_variant_name_is_quoted_in_the_error():
    d = copy.deepcopy(GOOD)
    d["variants"]["alpha_0.05"] = {"algo.actor_lr": 0.01}
    with pytest.raises(SpecError) as e:
        parse_spec(yaml.safe_dump(d))
    assert ("variants.alpha_0.05", "profile and variant names are lowercase letters, digits, '_' and '-', "
            "got 'alpha_0.05'") in e.value.errors
