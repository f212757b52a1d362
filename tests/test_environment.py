"""The pinned lock (what CI installs) and the conda file (for --sdm conda) must agree."""

import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "envs/requirements.lock").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.strip().split("==")
            pins[_norm(name)] = version
    return pins


def test_lock_is_fully_pinned():
    for line in (ROOT / "envs/requirements.lock").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            assert re.fullmatch(r"[A-Za-z0-9_.\-\[\]]+==[^=\s]+", line.strip()), line


def test_conda_environment_agrees_with_lock():
    env = yaml.safe_load((ROOT / "envs/environment.yaml").read_text())
    pip_section = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict))
    lock = _lock()
    pinned = [p for p in pip_section if "==" in p]
    assert pinned, "the conda file pins nothing"
    for entry in pinned:
        name, version = entry.split("==")
        assert lock.get(_norm(name)) == version, f"{name}: conda {version}, lock {lock.get(_norm(name))}"
    assert any(p.startswith("python=3.11") for p in env["dependencies"] if isinstance(p, str))


def test_every_declared_dependency_is_locked_and_in_conda_file():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    env = (ROOT / "envs/environment.yaml").read_text()
    lock = _lock()
    for dep in deps:
        name = re.split(r"[<>=!~\[ ]", dep)[0]
        assert _norm(name) in lock, f"{name} is declared in pyproject.toml but not locked"
        assert f"{name}==" in env, f"{name} is missing from envs/environment.yaml"
    assert lock["torch"] == "2.13.0", "torch must stay pinned to the local CPU wheel"
