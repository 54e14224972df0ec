"""Sweep configuration (TOML), validated before anything runs."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from paths import FIXTURES
from solvers import REGISTRY


class ConfigError(ValueError):
    pass


@dataclass
class Config:
    fixtures: list[str]
    kappas: list[float]
    solvers: dict[str, list]  # name -> grids ([Np, Nv] for DPs, N otherwise)
    repeat: int = 3
    timeout_s: float = 60.0
    jobs: int = 1
    reference_grid: int = 1600
    second_grid: int = 3200
    source: str = ""
    raw: dict = field(default_factory=dict)

    def tasks(self) -> list[dict]:
        out = []
        for fx in self.fixtures:
            for kappa in self.kappas:
                for name, grids in self.solvers.items():
                    for g in grids:
                        grid, nv = (g[0], g[1]) if isinstance(g, list) else (g, None)
                        out.append({"solver": name, "fixture": fx, "kappa": kappa,
                                    "grid": grid, "nv": nv})
        return out


def task_key(t: dict) -> str:
    nv = "" if t.get("nv") in (None, "") else int(float(t["nv"]))
    return f"{t['solver']}|{t['fixture']}|{float(t['kappa']):g}|{int(float(t['grid']))}|{nv}"


def load_config(path: str | Path, overrides: dict | None = None) -> Config:
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: {e}") from None
    overrides = overrides or {}
    solvers_raw = raw.get("solvers", {})
    if not isinstance(solvers_raw, dict) or not solvers_raw:
        raise ConfigError(f"{path}: no [solvers.NAME] tables")
    solvers = {}
    for name, tbl in solvers_raw.items():
        if name not in REGISTRY:
            raise ConfigError(f"{path}: unknown solver {name!r}; valid: {', '.join(REGISTRY)}")
        grids = tbl.get("grids") if isinstance(tbl, dict) else None
        if not grids:
            raise ConfigError(f"{path}: solvers.{name}: 'grids' must be a non-empty list")
        dp = "nv" in REGISTRY[name].params
        for g in grids:
            ok = (isinstance(g, list) and len(g) == 2 and all(isinstance(x, int) and x >= 2 for x in g)
                  if dp else isinstance(g, int) and g >= 2)
            if not ok:
                want = "[Np, Nv] with integers >= 2" if dp else "an integer >= 2"
                raise ConfigError(f"{path}: solvers.{name}: grid {g!r} must be {want}")
        solvers[name] = grids
    if overrides.get("solvers"):
        unknown = [s for s in overrides["solvers"] if s not in REGISTRY]
        if unknown:
            raise ConfigError(f"unknown solver(s) {unknown}; valid: {', '.join(REGISTRY)}")
        missing = [s for s in overrides["solvers"] if s not in solvers]
        if missing:
            raise ConfigError(f"solver(s) {missing} have no grids in {path}")
        solvers = {s: solvers[s] for s in overrides["solvers"]}
    if overrides.get("grids"):
        solvers = {s: [g for g in gs if (g[0] if isinstance(g, list) else g) in overrides["grids"]]
                   for s, gs in solvers.items()}
        solvers = {s: gs for s, gs in solvers.items() if gs}
    fixtures = overrides.get("fixtures") or raw.get("fixtures", list(FIXTURES))
    for f in fixtures:
        if f not in FIXTURES:
            raise ConfigError(f"{path}: unknown fixture {f!r}; valid: {', '.join(FIXTURES)}")
    kappas = overrides.get("kappas") or raw.get("kappas", [1.0])
    for k in kappas:
        if not isinstance(k, int | float) or not 0 <= k <= 1:
            raise ConfigError(f"{path}: kappa {k!r} must be a number in [0, 1]")
    ref = raw.get("reference", {})
    cfg = Config(fixtures=list(fixtures), kappas=[float(k) for k in kappas], solvers=solvers,
                 repeat=int(overrides.get("repeat") or raw.get("repeat", 3)),
                 timeout_s=float(overrides.get("timeout_s") or raw.get("timeout_s", 60)),
                 jobs=int(overrides.get("jobs") or raw.get("jobs", 1)),
                 reference_grid=int(ref.get("grid", 1600)),
                 second_grid=int(ref.get("second_grid", 3200)), source=str(path), raw=raw)
    for name, v in (("repeat", cfg.repeat), ("jobs", cfg.jobs), ("reference.grid", cfg.reference_grid)):
        if v < 1:
            raise ConfigError(f"{path}: {name} must be at least 1, got {v}")
    if cfg.timeout_s <= 0:
        raise ConfigError(f"{path}: timeout_s must be positive")
    return cfg
