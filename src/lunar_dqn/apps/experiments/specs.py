"""Experiment specs: a base config, variants and axes (a grid), seeds; expanded into runs.

A spec is a YAML file (the paper's experiments ship in ``specs/*.yaml``)::

    name: gamma                         # default: the file's stem
    title: Discount factor γ
    description: one line for `lunar-dqn experiment list`
    paper: true                         # one of the paper's experiments (run by `reproduce`)
    preset: paper                       # or config: FILE.yaml (relative to the spec)
    overrides: {}                       # applied to the base
    variants:                           # optional: named sets of values
      - {label: "no replay", set: {memory_size: 32, batch_size: 32, learning_starts: 32}}
    cumulative: false                   # true: each variant adds to the previous one's set
    axes:                               # optional: key -> values; several axes form a grid
      gamma: [0.87, 0.93, 0.96, 0.99, 0.995, 0.999]
    seeds: 2                            # repeats of every variant (seeds base.seed, base.seed + 1, ...;
                                        # `--variant-seeds LABEL=N` gives one variant more)
    findings: [...]                     # the paper's claims, checked by the report
    figures: [...]                      # which figures the report draws

A run's config is: base ← overrides ← its variant's set ← its axis values ← ``--set``, then its
seed. Its id is a short hash of that whole config, so the same config in two experiments is one
run, and a rerun recognises what is already done.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from lunar_dqn.apps.specfile import SpecError, format_value, parse_base, positive_int
from lunar_dqn.config import ID_NEUTRAL, Config, check_keys, layer_values, make_config, parse_yaml, read_yaml
from lunar_dqn.errors import ConfigError

SPEC_KEYS = ("name", "title", "description", "paper", "paper_says", "preset", "config", "overrides", "variants",
             "cumulative", "axes", "seeds", "findings", "figures")  # paper_says: its words, quoted in the report
# a finding's kind -> what it names: variant labels, or [A, B] pairs of them (the report's
# lunar_dqn.apps.experiments.verdicts.VERDICTS has one rule per kind)
FINDING_KINDS = {"solved": "labels", "never_solved": "labels", "best": "labels",
                 "better": "pairs", "faster": "pairs", "similar": "pairs"}
FIGURE_KINDS = ("run_curve", "box", "mean_curves")


@dataclass(frozen=True)
class Run:
    """One training run of an experiment: a full config (seed included) and how it came about."""

    id: str                 # short hash of the full config
    experiment: str
    variant: str            # label of its variant (values other than the seed)
    seed: int
    config: Config


@dataclass(frozen=True)
class Spec:
    name: str
    title: str
    description: str
    paper: bool
    preset: str | None
    config_file: Path | None
    overrides: dict[str, Any]
    variants: list[tuple[str, dict[str, Any]]]   # (label, values) after expanding the grid
    varied: tuple[str, ...]                      # keys that some variant sets
    axis_keys: tuple[str, ...]
    seeds: int
    findings: list[dict[str, Any]] = field(default_factory=list)
    figures: list[dict[str, Any]] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)

    def expand(self, seeds: int | None = None, overrides: dict[str, Any] | None = None,
               variant_seeds: dict[str, int] | None = None) -> list[Run]:
        """Every run, variant by variant, seed by seed. ``seeds`` replaces the spec's repeats;
        ``variant_seeds`` (label -> repeats, from ``--variant-seeds``) replaces them for those
        variants (more seeds where a variant's seeds disagree); ``overrides`` (from ``--set``) win
        over everything but may not set an axis's key."""
        count = self.seeds if seeds is None else seeds
        if count < 1:
            raise SpecError(f"--seeds {count} is invalid: expected at least 1")
        variant_seeds = dict(variant_seeds or {})
        labels = [label for label, _ in self.variants]
        for label, n in variant_seeds.items():
            if label not in labels:
                raise SpecError(f"--variant-seeds {label}={n}: experiment {self.name} has no variant {label!r} "
                                f"(its variants: {', '.join(labels)})")
            if n < 1:
                raise SpecError(f"--variant-seeds {label}={n} is invalid: expected at least 1")
        overrides = dict(overrides or {})
        for key in overrides:
            if key in self.axis_keys:
                raise SpecError(f"--set {key}=... conflicts with experiment {self.name}, which varies {key}; "
                                "drop the --set or use another experiment")
            if key == "seed":
                raise SpecError("--set seed=... is not allowed in an experiment; use --seeds N for repeats")
        runs: list[Run] = []
        seen: dict[str, str] = {}
        for label, values in self.variants:
            merged = layer_values(layer_values(dict(self.overrides), values), overrides)
            try:
                base = make_config(self.preset, self.config_file, merged)
            except ConfigError as exc:
                raise SpecError(f"experiment {self.name}, variant {label}: {exc}") from None
            for i in range(variant_seeds.get(label, count)):
                config = base.replace(seed=base.seed + i)
                rid = run_id(config)
                if rid in seen:
                    raise SpecError(f"experiment {self.name}: variants {seen[rid]!r} and {label!r} give the same "
                                    "config (a --set may have overridden what tells them apart)")
                seen[rid] = label
                runs.append(Run(rid, self.name, label, config.seed, config))
        return runs


def run_id(config: Config) -> str:
    """A short, stable hash of the full config (12 hex digits); a key added since ids were first
    committed is left out at the value that trains as before it (:data:`ID_NEUTRAL`)."""
    values = {k: v for k, v in config.to_dict().items() if k not in ID_NEUTRAL or v != ID_NEUTRAL[k]}
    text = json.dumps(values, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def shipped_names() -> list[str]:
    """Names of the specs shipped in the package, the paper's first, in the paper's order."""
    folder = resources.files("lunar_dqn.apps.experiments") / "specs"
    names = [p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml")]
    order = {name: i for i, name in enumerate(PAPER_ORDER)}
    return sorted(names, key=lambda n: (order.get(n, len(order)), n))


def paper_names() -> list[str]:
    """The shipped specs marked ``paper: true`` (what ``reproduce`` runs), in the paper's order;
    read from their files' top-level keys only (no preset parsing or grid expansion: the parser
    lists them in ``reproduce --help``)."""
    folder = resources.files("lunar_dqn.apps.experiments") / "specs"
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    return [n for n in shipped_names() if (yaml.load((folder / f"{n}.yaml").read_text(), loader) or {}).get("paper")]


PAPER_ORDER = ("replay", "netsize", "gamma", "epsilon_start", "epsilon_decay", "epsilon_min", "learning_rate",
               "memory_size", "sample_size", "modern")


def load_spec(name_or_path: str | Path) -> Spec:
    """A shipped spec by name (``lunar-dqn experiment list``), or a spec YAML file."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if text_name in shipped_names() and not path.is_file():
        text = (resources.files("lunar_dqn.apps.experiments") / "specs" / f"{text_name}.yaml").read_text()
        return parse_spec(parse_yaml(text, f"spec {text_name}", SpecError), text_name, None)
    if not path.is_file():
        import difflib

        close = difflib.get_close_matches(text_name, shipped_names(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SpecError(f"no experiment {text_name!r}{hint}: give a spec file or one of "
                        f"{', '.join(shipped_names())} (lunar-dqn experiment list)")
    return parse_spec(read_yaml(path, f"spec file {path}", SpecError), path.stem, path.parent)


def parse_spec(data: Any, default_name: str, folder: Path | None) -> Spec:
    """Validate a spec mapping and expand its grid of variants (not yet its seeds)."""
    check_keys(data, f"spec {default_name}", SPEC_KEYS, SpecError)
    name = str(data.get("name") or default_name)
    where = f"spec {name}"
    preset, config_file = parse_base(data, where, folder)
    overrides = _mapping(data.get("overrides"), f"{where}: overrides")
    seeds = positive_int(data.get("seeds", 1), "seeds", where)

    variants = _variants(data.get("variants"), bool(data.get("cumulative", False)), where)
    axes = _mapping(data.get("axes"), f"{where}: axes")
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f"{where}: axis {key} must be a non-empty list of values")
        if key == "seed":
            raise SpecError(f"{where}: seed cannot be an axis; use seeds: N")
    grid: list[tuple[str, dict[str, Any]]] = []
    for (vlabel, vset), combo in itertools.product(variants, itertools.product(*axes.values())):
        values = dict(vset)
        parts = [vlabel] if vlabel else []
        for key, value in zip(axes, combo, strict=True):
            values[key] = value
            parts.append(format_value(value) if len(axes) == 1 else f"{key}={format_value(value)}")
        grid.append((", ".join(parts) or "base", values))
    labels = [label for label, _ in grid]
    dupes = sorted({label for label in labels if labels.count(label) > 1})
    if dupes:
        raise SpecError(f"{where}: variant labels must differ; repeated: {', '.join(dupes)}")
    varied = tuple(dict.fromkeys(k for _, values in grid for k in values))

    findings = data.get("findings") or []
    if not isinstance(findings, list):
        raise SpecError(f"{where}: findings must be a list")
    for finding in findings:
        _check_finding(finding, set(labels), where)
    figures = [{"kind": "box"}, {"kind": "mean_curves"}] if data.get("figures") is None else data["figures"]
    if not isinstance(figures, list):
        raise SpecError(f"{where}: figures must be a list")
    for figure in figures:
        if not isinstance(figure, dict) or figure.get("kind") not in FIGURE_KINDS:
            raise SpecError(f"{where}: each figure needs kind: one of {', '.join(FIGURE_KINDS)}")
        if figure["kind"] == "run_curve" and figure.get("variant") not in labels:
            raise SpecError(f"{where}: run_curve figure names unknown variant {figure.get('variant')!r}")
    spec = Spec(name, str(data.get("title") or name), str(data.get("description") or ""), bool(data.get("paper")),
                preset, config_file, overrides, grid, varied, tuple(axes), seeds, findings, figures, data)
    spec.expand(seeds=1)  # validates every variant's config now, with a message naming it
    return spec


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SpecError(f"{where} must be a mapping of key: value")
    return dict(value)


def _variants(raw: Any, cumulative: bool, where: str) -> list[tuple[str, dict[str, Any]]]:
    if raw is None:
        return [("", {})]
    if not isinstance(raw, list) or not raw:
        raise SpecError(f"{where}: variants must be a non-empty list of {{label: ..., set: {{...}}}}")
    out: list[tuple[str, dict[str, Any]]] = []
    acc: dict[str, Any] = {}
    for item in raw:
        if not isinstance(item, dict) or "label" not in item or set(item) - {"label", "set"}:
            raise SpecError(f"{where}: each variant is {{label: NAME, set: {{key: value}}}}, got {item!r}")
        values = _mapping(item.get("set"), f"{where}: variant {item['label']} set")
        if "preset" in values:  # `set: {preset: NAME}`: every value of that preset (one place for defaults)
            try:
                full = make_config(str(values.pop("preset"))).to_dict()
            except ConfigError as exc:
                raise SpecError(f"{where}: variant {item['label']}: {exc}") from None
            full.pop("seed")
            values = {**full, **values}
        acc = layer_values(acc, values) if cumulative else values
        out.append((str(item["label"]), dict(acc)))
    return out


def _check_finding(finding: Any, labels: set[str], where: str) -> None:
    if not isinstance(finding, dict) or "claim" not in finding:
        raise SpecError(f"{where}: each finding is {{claim: TEXT, <kind>: [variants]}}, got {finding!r}")
    kinds = [k for k in finding if k in FINDING_KINDS]
    if len(kinds) != 1:
        raise SpecError(f"{where}: finding {finding['claim']!r} needs exactly one of {', '.join(FINDING_KINDS)}")
    value = finding[kinds[0]]
    pairs = FINDING_KINDS[kinds[0]] == "pairs"
    items = value if isinstance(value, list) else [value]
    if pairs and items and not isinstance(items[0], list):
        items = [items]
    names = [str(x) for item in items for x in (item if pairs else [item])]
    if pairs and any(not isinstance(item, list) or len(item) != 2 for item in items):
        raise SpecError(f"{where}: finding {finding['claim']!r}: {kinds[0]} takes a pair [A, B] or a list of pairs")
    for n in names:
        if n not in labels:
            raise SpecError(f"{where}: finding {finding['claim']!r} names unknown variant {n!r}; "
                            f"variants: {', '.join(sorted(labels))}")
    if finding.get("by", "episodes") not in ("episodes", "env_steps"):
        raise SpecError(f"{where}: finding {finding['claim']!r}: by must be episodes or env_steps")


def finding_pairs(finding: dict[str, Any]) -> tuple[str, list[Any]]:
    """(kind, items): items are labels, or [A, B] pairs for better/faster/similar."""
    kind = next(k for k in finding if k in FINDING_KINDS)
    value = finding[kind]
    items = value if isinstance(value, list) else [value]
    if FINDING_KINDS[kind] == "pairs":
        items = [items] if items and not isinstance(items[0], list) else items
        return kind, [[str(a), str(b)] for a, b in items]
    return kind, [str(x) for x in items]
