"""Campaign files: studies over scenarios and controllers, expanded into trials.

A campaign file (``config/campaigns/*.toml``, ``schema_version = 1``) lists studies. A study
flies each of its ``variants`` on the ``vary`` role (or on every vehicle: ``vary = "all"``) of
each of its scenarios, the other roles flying their ``fixed`` variant (the scenario's own
controller when not listed), ``trials`` times with seeds ``first_seed, first_seed + 1, ...``
(the same seeds in every case, so cases are compared on the same turbulence, sensor noise and
latency jitter). See config/campaigns/paper.toml for every key.

The file itself is checked strictly (ConfigError naming file and key). What a study names,
scenarios, roles and controller variants, is checked per case when the campaign is expanded:
a case that cannot be flown becomes trials that carry the error, so the rest of the campaign
still runs and the summary reports it.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

from groundstation.campaign.scenarios import OVERRIDABLE, Scenario, load_scenario
from groundstation.config.load import checked_table
from groundstation.control.settings import VARIANTS
from models.plant.profiles import knode_model_path, load_profile
from models.schema import (
    ConfigError,
    bounded,
    build,
    check_schema_version,
    merged,
    read_toml,
)

SCHEMA_VERSION = 1
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
PaperStudy = Literal["", "centre", "bottom", "tight", "transient"]


@dataclass(frozen=True)
class Study:
    """One ``[[studies]]`` entry."""

    name: str = bounded(doc="study id, [A-Za-z0-9][A-Za-z0-9_.-]*")
    scenarios: tuple[str, ...] = bounded(doc="scenario names (files in scenario_dir) or paths")
    variants: tuple[str, ...] = bounded(doc="controller variants flown on the vary role")
    vary: str = bounded("all", doc="role that flies each variant, or all")
    fixed: dict[str, str] = bounded({}, doc="role -> variant of the other roles")
    title: str = bounded("", doc="heading in the report")
    paper: PaperStudy = bounded("", doc="the paper's study this reproduces (report)")
    time_history: str = bounded("", doc="variant whose first trial is plotted over time")
    downwash_file: str = bounded("", doc="DW table the varied roles' controllers use")
    downwash_knode_model: str = bounded(
        "", doc="KNODE-DW residual trained on downwash_file's constants, for the varied roles"
    )


@dataclass(frozen=True)
class _CampaignFile:
    schema_version: int
    name: str
    studies: tuple[Study, ...]
    description: str = ""
    trials: int = bounded(5, ge=1, le=1000)
    first_seed: int = bounded(1, ge=0, le=2**31)
    scenario_dir: Path = Path("../scenarios")
    flight_logs: Literal["all", "first", "none"] = "all"
    trajectory: dict[str, Any] = field(default_factory=dict)
    plant: dict[str, Any] = field(default_factory=dict)
    plant_profile: str = ""
    knode_seed: int = bounded(0, ge=0)


@dataclass(frozen=True)
class Campaign:
    """A loaded campaign file. ``overrides`` are tables laid over every scenario's."""

    name: str
    path: Path
    description: str
    studies: tuple[Study, ...]
    trials: int
    first_seed: int
    scenario_dir: Path
    flight_logs: str
    overrides: dict[str, dict[str, Any]]
    plant_profile: str = ""
    knode_model: str = ""  # the plant's own KNODE-DW residual ("": the controllers' own)

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(range(self.first_seed, self.first_seed + self.trials))


@dataclass(frozen=True)
class TrialSpec:
    """One trial: a case (study, scenario, variant) and a seed. ``error`` is set when the case
    cannot be flown (then nothing is simulated). ``controllers``: role -> variant."""

    trial_id: str
    study: str
    scenario: str
    variant: str
    seed: int
    scenario_path: Path | None
    controllers: tuple[tuple[str, str], ...]
    overrides: str  # JSON of the campaign's tables laid over the scenario
    campaign_path: Path
    keep_log: bool
    error: str = ""
    code: str = ""  # code_fingerprint() of the source that flies it
    knode_model: str = ""  # KNODE-DW residual of every knode variant ("": the config's)
    downwash_file: str = ""  # the study's DW table ("": the scenario's constants)
    downwash_roles: tuple[str, ...] = ()  # the roles that fly it
    downwash_knode_model: str = ""  # their KNODE-DW residual, trained on the table

    @property
    def case(self) -> tuple[str, str, str]:
        return (self.study, self.scenario, self.variant)

    @property
    def spec_hash(self) -> str:
        """Changes when anything that decides the flight changes: the scenario and base files,
        the tables and residuals their controllers read, the controllers, the seed, the
        campaign's overrides and residual, and the flight code."""
        files = [self.scenario_path] if self.scenario_path else []
        if self.scenario_path and self.scenario_path.is_file():
            base = read_toml(self.scenario_path).get("base")
            if isinstance(base, str):
                files.append((self.scenario_path.parent / base).resolve())
        files += [f for toml in list(files) for f in _controller_files(toml)]
        files += [Path(f) for f in (self.knode_model, self.downwash_file) if f]
        if self.downwash_knode_model:
            files += [Path(self.downwash_knode_model).with_suffix(s) for s in (".npz", ".json")]
        digest = hashlib.sha256()
        for f in files:
            digest.update(f.read_bytes() if f.is_file() else b"missing")
        digest.update(
            repr(
                (self.controllers, self.seed, self.overrides, self.error, self.code)
                + ((self.knode_model,) if self.knode_model else ())
                + ((self.downwash_file, self.downwash_roles) if self.downwash_file else ())
                + ((self.downwash_knode_model,) if self.downwash_knode_model else ())
            ).encode()
        )
        return digest.hexdigest()[:16]


def code_fingerprint() -> str:
    """A hash of the source and data that decide a simulated flight (groundstation outside
    its campaign package, models, drivers: code, parameter files, trained models), so records
    made by other code are not reused."""
    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha256()
    for package in ("groundstation", "models", "drivers"):
        for path in sorted((root / package).rglob("*")):
            if path.suffix not in _CODE_SUFFIXES or "campaign" in path.relative_to(root).parts:
                continue
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


_CODE_SUFFIXES = {".py", ".toml", ".npz", ".json"}


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file (not yet its scenarios: see :func:`expand`)."""
    path = Path(path).resolve()
    data = read_toml(path)
    check_schema_version(data, path, SCHEMA_VERSION)
    raw = build(_CampaignFile, data, path)
    if not NAME.fullmatch(raw.name):
        raise ConfigError(path, "name", "must match [A-Za-z0-9][A-Za-z0-9_.-]*")
    if not raw.studies:
        raise ConfigError(path, "studies", "lists no study")
    seen: set[str] = set()
    studies = list(raw.studies)
    for i, study in enumerate(raw.studies):
        key = f"studies[{i}]"
        if not NAME.fullmatch(study.name):
            raise ConfigError(path, f"{key}.name", "must match [A-Za-z0-9][A-Za-z0-9_.-]*")
        if study.name in seen:
            raise ConfigError(path, f"{key}.name", f"study {study.name!r} is defined twice")
        seen.add(study.name)
        for what in ("scenarios", "variants"):
            if not getattr(study, what):
                raise ConfigError(path, f"{key}.{what}", "is empty")
        if study.vary in study.fixed:
            raise ConfigError(path, f"{key}.fixed.{study.vary}", "is the role that varies")
        if study.downwash_file:
            table = checked_table(path, f"{key}.downwash_file", study.downwash_file)
            studies[i] = replace(study, downwash_file=str(table))
        if study.downwash_knode_model:
            model = _checked_knode(path, f"{key}.downwash_knode_model", study, studies[i])
            studies[i] = replace(studies[i], downwash_knode_model=str(model))
        knode_variants = [v for v in study.variants if "knode" in v]
        if study.downwash_file and knode_variants and not study.downwash_knode_model:
            raise ConfigError(
                path,
                f"{key}.variants",
                f"{knode_variants[0]} on downwash_file needs downwash_knode_model (a KNODE-DW "
                "residual completes only the DW constants it was trained on)",
            )
    plant = raw.plant
    if raw.plant_profile:
        try:
            plant = merged(load_profile(raw.plant_profile), raw.plant)
        except ConfigError as exc:
            raise ConfigError(path, "plant_profile", exc.reason) from None
    overrides = {k: v for k, v in (("trajectory", raw.trajectory), ("plant", plant)) if v}
    for table, values in overrides.items():
        known = {f.name for f in fields(OVERRIDABLE[table])}
        for key in values:
            if key not in known:
                allowed = ", ".join(sorted(known))
                raise ConfigError(path, f"{table}.{key}", f"unknown key (allowed: {allowed})")
    return Campaign(
        raw.name,
        path,
        raw.description,
        tuple(studies),
        raw.trials,
        raw.first_seed,
        (path.parent / raw.scenario_dir).resolve(),
        raw.flight_logs,
        overrides,
        raw.plant_profile,
        str(knode_model_path(raw.plant_profile, raw.knode_seed)) if raw.plant_profile else "",
    )


def scenario_path(campaign: Campaign, name: str) -> Path:
    """A scenario named in a study: a file in scenario_dir, or a path (from the campaign)."""
    if name.endswith(".toml") or "/" in name:
        return (campaign.path.parent / name).resolve()
    return campaign.scenario_dir / f"{name}.toml"


def _checked_knode(path: Path, key: str, study: Study, resolved: Study) -> Path:
    """A study's ``downwash_knode_model`` (relative to the campaign file), read and checked
    against its ``downwash_file``: a residual completes only the DW constants it was trained
    on (models.knode.constants), so a model trained on others is refused here, not in each
    trial."""
    from models import knode
    from models.downwash_table import controller_downwash
    from models.knode.constants import TRAINED_SET

    if not study.downwash_file:
        raise ConfigError(path, key, "needs the study's downwash_file (the table it completes)")
    model = (path.parent / study.downwash_knode_model).resolve()
    table = controller_downwash(TRAINED_SET, Path(resolved.downwash_file))
    try:
        why = knode.mismatch(knode.load_knode(model), table, "downwash_file")
    except (knode.KnodeModelError, ValueError) as exc:
        hint = "python -m tools.knode.per_plant --plant <plant> --downwash-file <table>"
        raise ConfigError(path, key, f"{exc} (train it: {hint})") from None
    if why:
        raise ConfigError(path, key, f"{model.name} was {why}")
    return model.with_suffix(".npz")


def expand(campaign: Campaign) -> list[TrialSpec]:
    """Every trial of the campaign, in file order; unflyable cases carry their error."""
    specs: list[TrialSpec] = []
    scenarios: dict[str, Scenario | str] = {}
    overrides = json.dumps(campaign.overrides, sort_keys=True)
    code = code_fingerprint()
    for study in campaign.studies:
        for name in study.scenarios:
            if name not in scenarios:
                scenarios[name] = _load(campaign, name)
            loaded = scenarios[name]
            for variant in study.variants:
                controllers, error = (), loaded if isinstance(loaded, str) else ""
                if not error:
                    controllers, error = _assign(study, loaded, variant)
                for k, seed in enumerate(campaign.seeds):
                    keep = campaign.flight_logs == "all" or (
                        campaign.flight_logs == "first" and k == 0
                    )
                    specs.append(
                        TrialSpec(
                            trial_id=f"{study.name}__{_short(name)}__{variant}__s{seed}",
                            study=study.name,
                            scenario=_short(name),
                            variant=variant,
                            seed=seed,
                            scenario_path=None
                            if isinstance(loaded, str)
                            else scenario_path(campaign, name),
                            controllers=controllers,
                            overrides=overrides,
                            campaign_path=campaign.path,
                            keep_log=keep,
                            error=error,
                            code=code,
                            knode_model=campaign.knode_model,
                            downwash_file=study.downwash_file,
                            downwash_roles=_varied(study, loaded) if study.downwash_file else (),
                            downwash_knode_model=study.downwash_knode_model,
                        )
                    )
    return specs


def _varied(study: Study, scenario: Scenario | str) -> tuple[str, ...]:
    """The roles a study varies (every role of the scenario for ``vary = "all"``)."""
    if study.vary != "all":
        return (study.vary,)
    return () if isinstance(scenario, str) else tuple(scenario.roles)


def _short(name: str) -> str:
    """A scenario's name in trial ids: the file name without .toml."""
    return Path(name).name.removesuffix(".toml")


def _load(campaign: Campaign, name: str) -> Scenario | str:
    path = scenario_path(campaign, name)
    if not path.is_file():
        return f"scenario {name!r} not found ({path})"
    try:
        return load_scenario(path, campaign.overrides, campaign.path)
    except ConfigError as exc:
        return f"scenario {name!r}: {exc}"


def _assign(
    study: Study, scenario: Scenario, variant: str
) -> tuple[tuple[tuple[str, str], ...], str]:
    """role -> variant for one case, or the reason the case cannot be flown."""
    roles = list(scenario.roles)
    listed = ", ".join(roles)
    chosen = {role: scenario.config.controller_for(v).variant for role, v in scenario.roles.items()}
    if study.vary == "all":
        chosen = dict.fromkeys(roles, variant)
    elif study.vary in chosen:
        chosen[study.vary] = variant
    else:
        return (), f"role {study.vary!r} not in scenario {scenario.name} (roles: {listed})"
    for role, v in study.fixed.items():
        if role not in chosen:
            return (), f"role {role!r} not in scenario {scenario.name} (roles: {listed})"
        chosen[role] = v
    for role, v in chosen.items():
        if v not in VARIANTS:
            return (), f"unknown controller {v!r} for {role} (variants: {', '.join(VARIANTS)})"
    return tuple(chosen.items()), ""


def _controller_files(toml: Path) -> list[Path]:
    """The tables a flight file's controllers read (``downwash_file``, ``knode_model``),
    resolved from its directory: a refitted table or a retrained residual changes the
    flight without changing the file. A file that does not parse names nothing here (its
    trials carry the error)."""
    try:
        tables = read_toml(toml).get("controllers", {}) if toml.is_file() else {}
    except ConfigError:
        return []
    out = []
    for table in tables.values() if isinstance(tables, dict) else ():
        for key in ("downwash_file", "knode_model"):
            value = table.get(key) if isinstance(table, dict) else None
            if isinstance(value, str) and value:
                out.append((toml.parent / value).resolve())
    return out


def flight_config(spec: TrialSpec):
    """The FlightConfig a trial flies: its scenario with the campaign's tables and the case's
    controllers (raises ConfigError or KeyError when the files changed since expansion)."""
    overrides = json.loads(spec.overrides)
    scenario = load_scenario(spec.scenario_path, overrides, spec.campaign_path)
    config = scenario.config
    controllers = dict(config.controllers)
    for role, variant in spec.controllers:
        vehicle = scenario.roles[role]
        controllers[vehicle] = replace(controllers[vehicle], variant=variant)
        if spec.knode_model:  # the residual trained on this campaign's plant
            controllers[vehicle] = replace(controllers[vehicle], knode_model=spec.knode_model)
        if role in spec.downwash_roles:  # the study's identified DW constants
            table = Path(spec.downwash_file)
            controllers[vehicle] = replace(controllers[vehicle], downwash_file=table)
            if spec.downwash_knode_model:  # and the residual trained on them
                model = spec.downwash_knode_model
                controllers[vehicle] = replace(controllers[vehicle], knode_model=model)
    return scenario, replace(config, controllers=controllers)
