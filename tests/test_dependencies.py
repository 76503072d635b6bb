"""The dependency policy (README.md, "Dependencies") as pyproject.toml and the lock file apply it."""

import tomllib
from importlib import metadata
from pathlib import Path

import pytest

requirements = pytest.importorskip("packaging.requirements")
version = pytest.importorskip("packaging.version")

ROOT = Path(__file__).resolve().parents[1]
#: libraries whose minor releases break APIs: capped just above the newest release tested
CAPPED = {"rerun-sdk", "mujoco", "exudyn", "numba"}


def _declared():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [requirements.Requirement(r) for r in project["dependencies"]]
    reqs += [requirements.Requirement(r) for r in project["optional-dependencies"]["test"]]
    return {r.name: r for r in reqs}


def _lock():
    pins = {}
    for line in (ROOT / "requirements" / "lock.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            req = requirements.Requirement(line)
            (spec,) = req.specifier
            assert spec.operator == "==", line
            pins[req.name] = spec.version
    return pins


def test_every_dependency_has_a_lower_bound_and_the_api_breakers_an_upper_one():
    for name, req in _declared().items():
        ops = {s.operator for s in req.specifier}
        assert ">=" in ops, f"{name} has no lower bound"
        if name in CAPPED:
            assert "<" in ops, f"{name} has no upper bound"


def test_the_lock_pins_every_dependency_within_the_declared_bounds():
    pins = _lock()
    for name, req in _declared().items():
        assert name in pins, f"requirements/lock.txt does not pin {name}"
        assert req.specifier.contains(pins[name]), f"lock pins {name}=={pins[name]}, outside {req}"


def test_the_installed_versions_are_within_the_declared_bounds():
    # what this test run runs on is what the project declares (a stale environment says so)
    for name, req in _declared().items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            pytest.fail(f"{name} is declared but not installed")
        assert req.specifier.contains(installed, prereleases=True), f"{name} {installed} not in {req}"

