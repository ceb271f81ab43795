"""Stage 1 of the pipeline, spec: a YAML file becomes a validated, hashable `Spec`. Its parts:
`algos` (the registry: each `algo.name` with its config and learner class) and `catalog` (the
specs of a project, by id).

A spec file holds one experiment (env, algo, network, train, eval, seeds) plus named
`profiles` (budgets: smoke, short, full) and `variants` (ablations), both given as
dotted-path overrides. `resolve` applies a profile, then a variant, and validates again.
Every problem is reported at once, each with its dotted path. See specs/README.md.

Numbers: YAML 1.1 (PyYAML) reads `1e5` and `3e-4` as *strings*. Numeric fields accept such
numeric strings and convert them, so `total_steps: 1e5` means 100000; the resolved spec.yaml
written next to the results always holds plain numbers.

A `Spec` composes the configs that sit beside the code that reads them: `env` is an
`acbook.configs.EnvConfig`, `network` a `NetworkConfig`, `algo` the learner's own config
(`acbook.learners.configs`: `A2CConfig`, `PPOConfig`, `SACConfig`, picked by `algo.name`);
`train`, `eval` and `seeds` belong to the experiment and are defined here.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
)
from pydantic_core import PydanticCustomError

from acbook.configs import (_NUMERIC_STR, NAME_MAX, RESERVED_NAMES, Bool, Config, EnvConfig, NetworkConfig, PosInt,
                            Seed)
from acbook.experiments.spec.algos import ALGOS, AlgoSpec

PROFILES = ("smoke", "short", "full")   # the budgets every spec has: seconds (CI), minutes, the lecture's


@dataclass(frozen=True)
class Migration:
    """Schema version ``version - 1`` -> ``version``: ``section.key`` was added with ``default``,
    the value that reproduces what runs did before the key existed."""

    version: int
    section: str
    key: str
    default: Any


# The spec schema's history, oldest first. Version 1 is the schema of the first committed results.
# A key added later gets a migration here, so that every result made before it keeps its hash.
MIGRATIONS = (
    Migration(2, "train", "device", "cpu"),
    Migration(3, "env", "backend", "gymnasium"),
    Migration(4, "env", "threads", 2),
    Migration(5, "train", "threads", 1),
    Migration(6, "env", "clip_obs", None),
    Migration(7, "env", "clip_reward", None),
    Migration(8, "train", "warm_start", None),
    Migration(9, "algo", "log_advantages", False),
    Migration(10, "algo", "hidden_dtype", "float32"),
    Migration(11, "algo", "probe_every", 0),
)
SCHEMA_VERSION = MIGRATIONS[-1].version   # the schema this code reads and writes


def as_first_written(data: dict) -> dict:
    """``data`` (a spec's JSON, current schema) with each key that a migration added, and that holds
    the migration's default, taken out again: how a spec is hashed. A key set to anything else stays,
    so the spec hashes as a new experiment. Each migration undoes on its own, newest first."""
    for m in reversed(MIGRATIONS):
        section = data.get(m.section)
        if isinstance(section, dict) and section.get(m.key, m.default) == m.default:
            section.pop(m.key, None)
    return data


BASELINE = "baseline"
# Top-level keys a profile or variant may not override: they name the experiment itself.
_NOT_OVERRIDABLE = ("id", "profiles", "variants", "report")


class SpecError(Exception):
    """A spec is invalid. `errors` is a list of `(dotted_path, message)`, all reported at once."""

    def __init__(self, errors: list[tuple[str, str]], source: str | None = None):
        self.errors = list(errors)
        self.source = source
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f" in {self.source}" if self.source else ""
        n = len(self.errors)
        lines = [f"{n} error{'s' if n != 1 else ''}{where}:"]
        lines += [f"  {path or '<top level>'}: {msg}" for path, msg in self.errors]
        return "\n".join(lines)


_IdStr = Annotated[str, Field(pattern=r"^[a-z0-9-]+$", max_length=NAME_MAX)]
_NAME = r"^[a-z0-9][a-z0-9_-]*$"            # a profile or variant name: one folder of the results tree
_Name = Annotated[str, Field(pattern=_NAME, max_length=NAME_MAX)]


class WarmStartSpec(Config):
    """Start from the final checkpoint of another run with the same seed (chapter 10's critic
    lag): ``keep`` names the parts copied; everything else starts fresh. The three names are
    folder names (no '/' or '..'): the source is results/<spec>/<profile>/<variant>/seed=<k>."""

    spec: _IdStr                             # the source run's spec id (results/<spec>/...), ...
    profile: _Name                           # ... profile ...
    variant: _Name = "baseline"              # ... and variant
    keep: list[Literal["critic", "normalization"]] = ["critic", "normalization"]


class TrainSpec(Config):
    total_steps: PosInt                      # env steps, all envs together
    checkpoint_every: PosInt = 50            # updates
    log_every: PosInt = 10                   # updates (one updates.csv row each)
    device: Literal["cpu", "cuda", "auto"] = "cpu"  # where the networks live; auto: cuda if available
    threads: PosInt = 1                      # torch threads while learning (collection keeps one)
    warm_start: WarmStartSpec | None = None  # parts of another run's final state (None: all fresh)


class EvalSpec(Config):
    every_steps: PosInt = 10_000             # env steps between evaluations
    episodes: PosInt = 5
    deterministic: Bool = True


_ID = Annotated[str, Field(pattern=r"^[a-z0-9-]+$", max_length=NAME_MAX)]


class Spec(Config):
    """One fully resolved experiment: what a learner receives as ``Learner(spec, seed)``."""

    id: _ID                                  # results go to results/<id>/
    description: str = ""
    env: EnvConfig
    algo: AlgoSpec
    network: NetworkConfig = NetworkConfig()
    train: TrainSpec
    eval: EvalSpec = EvalSpec()
    seeds: Annotated[list[Seed], Field(min_length=1)]

    @field_validator("seeds")
    @classmethod
    def _unique_seeds(cls, v: list[int]) -> list[int]:
        dup = sorted({s for s in v if v.count(s) > 1})
        if dup:
            raise PydanticCustomError("acbook", "seeds must be unique; repeated: {dup}",
                                      {"dup": ", ".join(map(str, dup))})
        return v

    def content_hash(self) -> str:
        """sha256 of the canonical JSON of everything that shapes one seed's run.

        `description` (prose) and `seeds` (each seed is its own run directory) are left out,
        so editing the prose or adding seeds does not invalidate existing results. The data is
        hashed as first written (`as_first_written`, by the schema's `MIGRATIONS`): a key added after
        results existed does not change their hash while it holds its migration's default.
        A float -0.0 is hashed as 0.0: the two are the same value, so the same experiment.
        """
        data = as_first_written(self.model_dump(mode="json", exclude={"description", "seeds"}))
        canon = json.dumps(_positive_zero(data), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(canon.encode()).hexdigest()

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)


def _positive_zero(v: Any) -> Any:
    """``v`` with every float -0.0 in it replaced by 0.0 (JSON writes the two differently)."""
    if isinstance(v, dict):
        return {k: _positive_zero(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_positive_zero(x) for x in v]
    return 0.0 if isinstance(v, float) and v == 0 else v


Overrides = dict[str, Any]


class SpecFile(Spec):
    """A spec file as written: the base experiment plus its profiles and variants."""

    profiles: dict[_Name, Overrides]
    variants: dict[_Name, Overrides] = {}
    report: str | None = None                # jupytext .md or .ipynb, relative to the project root

    _raw: dict = PrivateAttr(default_factory=dict)
    _source: str | None = PrivateAttr(default=None)

    @field_validator("profiles")
    @classmethod
    def _required_profiles(cls, v: dict) -> dict:
        missing = [p for p in PROFILES if p not in v]
        if missing:
            raise PydanticCustomError("acbook", "missing required profile(s): {m} (smoke, short and full are required)",
                                      {"m": ", ".join(missing)})
        return v

    @field_validator("variants")
    @classmethod
    def _no_baseline(cls, v: dict) -> dict:
        if BASELINE in v:
            raise PydanticCustomError("acbook", "'baseline' is implicit (the spec without overrides); use another name", {})
        return _not_reserved(v, "variant")

    @field_validator("profiles", mode="after")
    @classmethod
    def _profiles_not_reserved(cls, v: dict) -> dict:
        return _not_reserved(v, "profile")

    @field_validator("report")
    @classmethod
    def _report_kind(cls, v: str | None) -> str | None:
        if v is not None and Path(v).suffix not in (".md", ".ipynb"):
            raise PydanticCustomError("acbook", "report must be a jupytext .md or an .ipynb file, got {v}", {"v": repr(v)})
        return v

    @classmethod
    def from_data(cls, data: dict, source: str | None) -> SpecFile:
        """Validate a file's data and keep it as written (what `resolve` applies overrides to)."""
        sf = cls.model_validate(data)
        sf._raw, sf._source = copy.deepcopy(data), source
        return sf

    @property
    def source(self) -> str | None:
        return self._source

    @property
    def written(self) -> dict:
        """The file's data as written ({} for a SpecFile not read from a file)."""
        return self._raw

    def variant_names(self) -> list[str]:
        return [BASELINE, *self.variants]


def _not_reserved(v: dict, what: str) -> dict:
    bad = [k for k in v if k in RESERVED_NAMES]
    if bad:
        raise PydanticCustomError("acbook", "{what} name {n} is reserved (the results tree uses {r})",
                                  {"what": what, "n": repr(bad[0]), "r": ", ".join(RESERVED_NAMES)})
    return v


# ----------------------------------------------------------------------------------------
# YAML loading: duplicate keys are an error (PyYAML would silently keep the last one).

class _Loader(yaml.SafeLoader):
    pass


def _construct_mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen[key] = loader.construct_object(value_node, deep=deep)
    return seen


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


MAX_DEPTH = 50   # a spec is a few levels deep; PyYAML's composer and pydantic recurse once per level


def _too_deep(text: str) -> str | None:
    """Why ``text`` is nested too deeply to load (None if it is not): read from PyYAML's event
    stream, which does not recurse, so a file nested 5,000 levels deep is named, not a RecursionError."""
    depth = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                mark = event.start_mark
                return (f"the YAML is nested more than {MAX_DEPTH} levels deep (at line {mark.line + 1}, column "
                        f"{mark.column + 1}); a spec is a few levels deep")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
    return None


def read_text(path: str | Path) -> str:
    """A spec file's text; SpecError naming the file if it is missing, unreadable or not UTF-8 text."""
    p = Path(path)
    if not p.is_file():
        raise SpecError([("", f"no such spec file: {p}")], str(p))
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise SpecError([("", f"cannot read the file: {e.strerror or e}")], str(p)) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SpecError([("", f"not a text file: byte {raw[e.start]:#04x} at offset {e.start} is not UTF-8; "
                              "a spec is YAML text")], str(p)) from None


def read_yaml(path: str | Path) -> Any:
    """A YAML file's data (spec rules: no duplicate keys, no tags, nesting limited); SpecError
    naming the file otherwise."""
    return _parse_yaml(read_text(path), str(path), mapping=False)


def _parse_yaml(text: str, source: str | None, mapping: bool = True) -> Any:
    try:
        deep = _too_deep(text)
        if deep:
            raise SpecError([("", deep)], source)
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e)
        raise SpecError([("", f"YAML syntax error{at}: {problem}")], source) from None
    except RecursionError:   # a structure _too_deep cannot see (aliases nested into each other)
        raise SpecError([("", "the YAML is nested too deeply to load; a spec is a few levels deep")], source) from None
    if not mapping:
        return data
    if data is None:
        raise SpecError([("", "the file is empty; a spec needs id, env, algo, train, seeds and profiles")], source)
    if not isinstance(data, dict):
        raise SpecError([("", f"the top level must be a mapping of sections (id, env, algo, ...), "
                              f"got {_kind(data)}")], source)
    return data


# ----------------------------------------------------------------------------------------
# Pydantic errors -> (dotted path, short message)

def _kind(v: Any) -> str:
    names = {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean",
             int: "an integer", float: "a number", type(None): "null"}
    return names.get(type(v), type(v).__name__)


def _show(v: Any) -> str:
    if isinstance(v, (dict, list)):
        return _kind(v)
    if isinstance(v, str) and not _NUMERIC_STR.match(v.strip()):
        return repr(v)
    if isinstance(v, str):
        return f"the string {v!r}"
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v)


def _strip_tags(loc: tuple) -> tuple:
    """Drop the discriminator tag pydantic inserts: ('algo', 'actor_critic', 'gamma')."""
    if len(loc) >= 2 and loc[0] == "algo" and loc[1] in ALGOS:
        return (loc[0], *loc[2:])
    return loc


def _model_at(root: type[BaseModel], path: tuple, data: dict) -> type[BaseModel] | None:
    """The pydantic model describing the mapping at `path` (None if it is not a section)."""
    model: type[BaseModel] | None = root
    node: Any = data
    for part in path:
        if model is None or part not in model.model_fields:
            return None
        node = node.get(part) if isinstance(node, dict) else None
        if part == "algo":
            name = node.get("name") if isinstance(node, dict) else None
            model = ALGOS.get(name)
        else:
            ann = model.model_fields[part].annotation   # a section, or an optional one (X | None)
            options = [a for a in (typing.get_args(ann) or (ann,)) if isinstance(a, type)]
            model = next((a for a in options if issubclass(a, BaseModel)), None)
    return model


def _unknown_key(root: type[BaseModel], loc: tuple, data: dict) -> str:
    key = loc[-1]
    model = _model_at(root, loc[:-1], data)
    valid = list(model.model_fields) if model else []
    valid = [k for k in valid if not k.startswith("_")]
    close = difflib.get_close_matches(str(key), valid, n=1, cutoff=0.5)
    hint = f" (did you mean {close[0]!r}?)" if close else (f"; valid keys: {', '.join(valid)}" if valid else "")
    return f"unknown key {key!r}{hint}"


def _raw_at(data: Any, loc: tuple, default: Any) -> Any:
    """The value as written in the file (pydantic reports it after our numeric conversion)."""
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
        else:
            return default
    return node


def _message(err: dict, root: type[BaseModel], loc: tuple, data: dict) -> str:
    t, ctx = err["type"], err.get("ctx", {})
    v = _raw_at(data, loc, err.get("input"))
    if t == "extra_forbidden":
        return _unknown_key(root, loc, data)
    if t == "missing":
        if loc == ("algo", "name"):
            return f"required key missing; known algorithms: {', '.join(ALGOS)}"
        return "required key missing"
    if t in ("union_tag_invalid", "union_tag_not_found"):
        if t == "union_tag_not_found" and isinstance(v, dict):
            return f"algo.name is missing; known algorithms: {', '.join(ALGOS)}"
        if not isinstance(v, dict):
            return f"expected a mapping, got {_show(v)}"
        return f"unknown algorithm {ctx.get('tag')!r}; known: {', '.join(ALGOS)}"
    if t in ("int_type", "int_parsing", "int_from_float"):
        return f"expected an integer, got {_show(v)}"
    if t == "finite_number":
        return f"must be a finite number, got {_show(v)}"
    if t == "string_too_long":
        return f"is longer than the {ctx.get('max_length')} characters a file name may have"
    if t in ("float_type", "float_parsing"):
        return f"expected a number, got {_show(v)}"
    if t in ("bool_type", "bool_parsing"):
        return f"expected true or false, got {_show(v)}"
    if t == "string_type":
        return f"expected a string, got {_show(v)}"
    if t in ("list_type", "tuple_type"):
        return f"expected a list, got {_show(v)}"
    if t in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping, got {_show(v)}"
    bounds = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
              "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}
    if t in bounds:
        k, op = bounds[t]
        return f"must be {op} {ctx[k]}, got {_show(v)}"
    if t == "literal_error":
        return f"must be one of {ctx.get('expected')}; got {_show(v)}"
    if t == "too_short":
        return f"must have at least {ctx.get('min_length')} item(s)"
    if t == "string_pattern_mismatch":
        if loc == ("id",):
            return f"must be lowercase letters, digits and '-' (it names results/<id>/), got {_show(v)}"
        if ctx.get("pattern") == _NAME:
            return (f"profile and variant names are lowercase letters, digits, '_' and '-', got "
                    f"{_show(err.get('input', v))}")  # the offending name, not the mapping under it
        return f"must match {ctx.get('pattern')}, got {_show(v)}"
    if t == "acbook":
        return err["msg"]
    if t == "value_error":
        return str(ctx.get("error", err["msg"]))
    return err["msg"]


def _translate(e: ValidationError, root: type[BaseModel], data: dict) -> list[tuple[str, str]]:
    out = []
    for err in e.errors():
        loc = _strip_tags(tuple(err["loc"]))
        # dict keys of profiles/variants are reported as '[key]' entries by pydantic
        loc = tuple(p for p in loc if p != "[key]")
        out.append((".".join(map(str, loc)), _message(err, root, loc, data)))
    return out


# ----------------------------------------------------------------------------------------
# Public API

def parse_spec(text: str, source: str | None = None) -> SpecFile:
    """Parse and validate spec text (the base experiment; profiles and variants unresolved)."""
    data = _parse_yaml(text, source)
    try:
        sf = SpecFile.from_data(data, source)
    except ValidationError as e:
        raise SpecError(_translate(e, SpecFile, data), source) from None
    errors: list[tuple[str, str]] = _beyond_float32(sf)   # in the base: named once, not per profile
    for section, table in (("profiles", sf.profiles), ("variants", sf.variants)):
        for name, overrides in table.items():
            _apply_overrides(copy.deepcopy(data), overrides, f"{section}.{name}", errors)
    if errors:
        raise SpecError(errors, source)
    return sf


def load_spec(path: str | Path) -> SpecFile:
    """Read a spec YAML file. Raises SpecError listing every problem with its dotted path."""
    return parse_spec(read_text(path), str(path))


def _check_override_path(parts: list[str], data: dict) -> str | None:
    """None if `parts` names a field of the schema, else the reason it does not."""
    if parts[0] in _NOT_OVERRIDABLE:
        return f"{parts[0]!r} cannot be overridden"
    model: type[BaseModel] | None = Spec
    for i, part in enumerate(parts):
        if model is None:
            return f"{'.'.join(parts[:i])!r} is a value, not a section"
        if part not in model.model_fields:
            valid = [".".join([*parts[:i], k]) for k in model.model_fields]
            valid = [k for k in valid if k.split(".")[0] not in _NOT_OVERRIDABLE]
            close = difflib.get_close_matches(".".join(parts[: i + 1]), valid, n=1, cutoff=0.5)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            return f"unknown key {'.'.join(parts[: i + 1])!r}{hint}"
        model = _model_at(Spec, tuple(parts[: i + 1]), data)
    return None


def _at(where: str, key: str) -> str:
    """The dotted path of ``key`` in override layer ``where`` ('profiles.smoke.algo.gamma'); a
    command-line layer ('--set') is named as the flag: '--set algo.gamma'."""
    return f"{where} {key}" if where.startswith("--") else f"{where}.{key}"


def _apply_overrides(data: dict, overrides: dict, where: str, errors: list) -> set[str]:
    applied = set()
    for key, value in overrides.items():
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*", key):
            errors.append((_at(where, str(key)), "an override key must be a dotted path such as 'algo.gamma'"))
            continue
        parts = key.split(".")
        reason = _check_override_path(parts, data)
        if reason:
            errors.append((_at(where, key), reason))
            continue
        node = data
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[parts[-1]] = copy.deepcopy(value)
        applied.add(key)
    return applied


def resolve(spec_file: SpecFile, profile: str = "smoke", variant: str = BASELINE,
            sets: Overrides | None = None) -> Spec:
    """Apply `profile`'s overrides, then `variant`'s, then `sets` (the command line's `--set
    key=value`, see `parse_sets`), and validate the result. Errors in `sets` are named
    '--set <dotted key>'."""
    src = spec_file.source
    unknown = []
    if profile not in spec_file.profiles:
        unknown.append(("profile", f"unknown profile {profile!r}{_did_you_mean(profile, spec_file.profiles)}; "
                                   f"valid: {', '.join(spec_file.profiles)}"))
    if variant != BASELINE and variant not in spec_file.variants:
        names = spec_file.variant_names()
        unknown.append(("variant", f"unknown variant {variant!r}{_did_you_mean(variant, names)}; "
                                   f"valid: {', '.join(names)}"))
    if unknown:
        raise SpecError(unknown, src)

    raw = spec_file.written or spec_file.model_dump(mode="json", exclude_unset=True)
    data = {k: copy.deepcopy(v) for k, v in raw.items() if k not in ("profiles", "variants", "report")}
    errors: list[tuple[str, str]] = []
    layers = [(f"profiles.{profile}", spec_file.profiles[profile])]
    if variant != BASELINE:
        layers.append((f"variants.{variant}", spec_file.variants[variant]))
    if sets:
        layers.append((SET_FLAG, sets))
    owner: dict[str, str] = {}  # override path -> the layer that set it last
    for where, overrides in layers:
        for key in _apply_overrides(data, overrides, where, errors):
            owner[key] = where
    if errors:
        raise SpecError(errors, src)
    try:
        spec = Spec.model_validate(data)
        found = []
    except ValidationError as e:
        spec, found = None, _translate(e, Spec, data)
    if spec is not None:  # checks across sections (a PPO minibatch against env.num_envs, say)
        found = (spec.algo.problems(spec.env, spec.train.total_steps)
                 + _warm_start_checks(spec, spec_file, profile, variant) + _beyond_float32(spec))
    for path, msg in found:
        hits = [k for k in owner if path == k or path.startswith(k + ".")]
        if hits:
            errors.append((_at(owner[hits[0]], path), msg))
        else:
            errors.append((path, f"{msg} (with profile {profile!r}, variant {variant!r})"))
    if errors:
        raise SpecError(errors, src) from None
    return spec


SET_FLAG = "--set"
_SAFE = re.compile(r"[a-z0-9_-]")


def parse_sets(items: list[str] | None) -> Overrides:
    """``["algo.gamma=0.9", ...]`` (the command line's ``--set key=value``) as overrides
    ``{"algo.gamma": 0.9}``: each value is read as YAML, as it would be in a spec file (``1e-4`` a
    numeric string that numeric fields convert, ``[32, 32]`` a list, nothing after '=' null). The keys
    and values are validated by `resolve`, as a variant's are. SpecError names '--set <key>'."""
    out: Overrides = {}
    errors: list[tuple[str, str]] = []
    for item in items or []:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key:
            errors.append((SET_FLAG, f"expected key=value, such as algo.gamma=0.99, got {item!r}"))
            continue
        if key in out:
            errors.append((_at(SET_FLAG, key), "given twice"))
            continue
        try:
            out[key] = _parse_yaml(text, None, mapping=False)
        except SpecError as e:
            errors += [(_at(SET_FLAG, key), msg) for _, msg in e.errors]
    if errors:
        raise SpecError(errors)
    return out


def set_variant_name(variant: str, sets: Overrides) -> str:
    """The results folder of a run with command-line overrides: ``set-algo.actor_lr=1e-4`` made a
    profile/variant name (lowercase letters, digits, '_' and '-'): ``set-algo_actor_lr-1e-4``, after
    ``<variant>-`` unless the variant is the baseline. A character that does not fit is written '_',
    and then (or when the name would pass the 255 a file name may have) the name ends with 8 hex
    digits of the overrides' sha256, so that two different overrides never share a folder."""
    parts = [f"{k.lower().replace('.', '_')}-{_text(v)}" for k, v in sets.items()]
    raw = "set-" + "-".join(parts)
    name = "".join(c if _SAFE.fullmatch(c) else "_" for c in raw)
    if variant != BASELINE:
        name = f"{variant}-{name}"
    digest = hashlib.sha256(json.dumps(sets, sort_keys=True, default=str).encode()).hexdigest()[:8]
    if name.removeprefix(f"{variant}-") != raw or len(name) > NAME_MAX:
        name = f"{name[:NAME_MAX - 9]}-{digest}"
    return name


def _text(v: Any) -> str:
    """A --set value as the user would have written it (YAML flow style), for a folder name."""
    if isinstance(v, str):
        return v
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


def _did_you_mean(name: str, choices) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


FLOAT32_MAX = 3.4028234663852886e38


def _beyond_float32(model: BaseModel, prefix: str = "") -> list[tuple[str, str]]:
    """(dotted path, message) for each float field too large for float32, which the learners'
    tensors hold (torch: "cannot be converted to type float without overflow", no field named)."""
    out = []
    for name in type(model).model_fields:
        v, path = getattr(model, name), f"{prefix}{name}"
        if isinstance(v, BaseModel):
            out += _beyond_float32(v, path + ".")
        elif isinstance(v, float) and abs(v) > FLOAT32_MAX:
            out.append((path, f"{v:g} is too large: the learners compute in float32, whose largest number is "
                              f"{FLOAT32_MAX:.1e}"))
    return out


def _warm_start_checks(spec: Spec, spec_file: SpecFile, profile: str, variant: str) -> list[tuple[str, str]]:
    ws = spec.train.warm_start
    if ws is not None and (ws.spec, ws.profile, ws.variant) == (spec.id, profile, variant):
        return [("train.warm_start", "a run cannot start from itself")]
    return []


def resolve_all(spec_file: SpecFile) -> dict[tuple[str, str], Spec]:
    """Every profile x variant combination, resolved; all errors of all of them in one SpecError."""
    out, errors = {}, []
    for profile in spec_file.profiles:
        for variant in spec_file.variant_names():
            try:
                out[(profile, variant)] = resolve(spec_file, profile, variant)
            except SpecError as e:
                errors += [err for err in e.errors if err not in errors]
    if errors:
        raise SpecError(errors, spec_file.source)
    return out
