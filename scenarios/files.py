"""Scenario files: TOML (read with the standard library's ``tomllib``), and the all-or-nothing
writer every output goes through (inside an output guard it obeys :mod:`scenarios.outputs`)."""

from __future__ import annotations

import os
import tempfile
import tomllib
from pathlib import Path

from .model import Bridge, Pass, Physics, Scenario, Sensor
from .outputs import _GUARD, MANIFEST, _manifest_text, check_output, note_input
from .roughness import Roughness
from .vehicles import vehicle_from_dict

__all__ = ["load", "save", "from_dict", "read_toml", "atomic_write", "write_files"]

_SECTIONS = {"bridge": Bridge, "vehicle": vehicle_from_dict, "sensor": Sensor, "physics": Physics}


def from_dict(data: dict) -> Scenario:
    """A :class:`Scenario` from the plain data of :meth:`Scenario.to_dict` (or a TOML file).

    Unknown keys raise ``ValueError`` naming them, so a typo in a file is not silently ignored;
    so does anything that is not a scenario (a table where a number belongs, a bad roughness
    spec, a number out of its range: :mod:`scenarios.validate`).
    """
    if not isinstance(data, dict):
        raise ValueError(f"a scenario must be a table of keys; got {type(data).__name__}")
    data = dict(data)
    kwargs = {}
    for key, cls in _SECTIONS.items():
        if key in data:
            section = data.pop(key)
            if not isinstance(section, dict):
                raise ValueError(f"[{key}] must be a table; got {section!r:.60}")
            try:
                kwargs[key] = cls(section) if key == "vehicle" else cls(**section)
            except TypeError as exc:
                raise ValueError(f"[{key}]: {exc}") from None
    if "passes" in data:
        passes = data.pop("passes")
        if not isinstance(passes, list) or not all(isinstance(p, dict) for p in passes):
            raise ValueError("passes must be a list of tables ([[passes]] in TOML)")
        try:
            kwargs["passes"] = tuple(Pass(**p) for p in passes)
        except TypeError as exc:
            raise ValueError(f"[[passes]]: {exc}") from None
    if "roughness" in data:
        try:
            kwargs["roughness"] = Roughness.from_spec(data.pop("roughness"))
        except ValueError as exc:
            raise ValueError(f"[roughness]: {exc}") from None
    allowed = {"name", "approach_length_m", "departure_length_m", "solver_step_s"}
    unknown = set(data) - allowed
    if unknown:
        raise ValueError(f"unknown scenario keys {sorted(unknown)}; allowed: "
                         f"{sorted(allowed | set(_SECTIONS) | {'passes', 'roughness'})}")
    if "name" in data and not isinstance(data["name"], str):
        raise ValueError(f"name must be a string; got {data['name']!r:.60}")
    kwargs.update(data)
    scenario = Scenario(**kwargs)
    _check_vehicle_dynamics(scenario)
    return scenario


def _check_vehicle_dynamics(scenario: Scenario) -> None:
    """The instrumented vehicle's suspension frequency and damping ratio (its sprung-mass
    reading, with each pass's added mass) in the range ``vbi estimate`` accepts for a vehicle
    file (:func:`scenarios.validate.vehicle_dynamics`): each field may be in its range and the
    vehicle still degenerate (k_v = 1e-9 N/m: 1.6e-7 Hz), which a scenario file would simulate
    and write a job for that the estimate then refuses. Checked for files (and sweeps) only: a
    Scenario built in code may hold a limit case (a suspension so soft the wheel passes the
    weight alone)."""
    from . import validate
    reading = getattr(scenario.vehicle, "sprung_mass_equivalent", None)
    if reading is None:                  # a general linear vehicle: no sprung-mass reading
        return
    body, k, c = reading()
    for i, p in enumerate(scenario.passes, 1):
        validate.vehicle_dynamics(f"[vehicle] ({scenario.vehicle.model}) in pass {i} (body "
                                  f"{body + p.added_mass_kg:g} kg)", body + p.added_mass_kg, k, c)


def read_toml(path, what: str, *, allow_empty: bool = False) -> dict:
    """A TOML file's contents, every failure a ``ValueError`` or ``OSError`` naming the file:
    missing, a folder, not UTF-8 (with the byte's line), not TOML, or empty (unless
    ``allow_empty``: an empty file would silently mean every default). ``what`` names the kind
    of file (``"scenario"``, ``"sweep"``, ``"vehicle"``, ``"job"``) in the messages. The file is
    an input of the running command (:func:`scenarios.outputs.note_input`)."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a folder, not a {what} file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such {what} file")
    note_input(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ValueError(f"{path}: line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x}); a "
                         f"{what} file is TOML, which is UTF-8") from None
    try:
        data = tomllib.loads(text)
    except (ValueError, RecursionError) as exc:   # TOMLDecodeError; an integer of > 4300 digits
        raise ValueError(f"{path}: not valid TOML ({exc or type(exc).__name__})") from None
    if not data and not allow_empty:
        raise ValueError(f"{path}: the {what} file is empty (no keys); an empty file would "
                         f"silently mean every default")
    return data


def load(path) -> Scenario:
    """Read a scenario from a TOML file (:func:`read_toml`, then :func:`from_dict`)."""
    path = Path(path)
    data = read_toml(path, "scenario")
    try:
        return from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def save(scenario: Scenario, path) -> Path:
    """Write ``scenario`` to a TOML file, atomically."""
    import tomli_w
    text = tomli_w.dumps(scenario.to_dict())
    return atomic_write(path, text)


def atomic_write(path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename: never half a file."""
    return write_files({path: data})[0]


def write_files(files: dict, *, owned: bool = False) -> list[Path]:
    """Write several files all or nothing: every one to a temporary file beside it, then rename.

    ``files`` maps a path to its content: ``str``, ``bytes``, or a callable that writes the file
    at the temporary path it is given. If anything fails, no new file is left and the files that
    were there before are as they were: a destination that is a folder, or one the output rules
    refuse (:func:`check_output`, inside an :func:`output_guard`), fails before anything is
    written, and a rename that fails undoes the renames before it (the files they replaced were
    kept aside until every rename succeeded). Inside a guard each folder's manifest is updated
    in the same all-or-nothing step. ``owned``: see :func:`check_output`.
    """
    for path in files:
        check_output(path, owned=owned)
    guard = _GUARD.get()
    staged, created, done = [], [], []
    try:
        for path, content in files.items():
            path = Path(path)
            missing = [d for d in (path.parent, *path.parent.parents) if not d.exists()]
            path.parent.mkdir(parents=True, exist_ok=True)
            created += missing
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
            staged.append((tmp, path))
            if callable(content):
                os.close(fd)
                content(Path(tmp))
            else:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(content.encode() if isinstance(content, str) else content)
        if guard is not None:                 # the manifests, renamed after the files they record
            by_folder: dict = {}
            for tmp, path in staged:
                by_folder.setdefault(path.parent, {})[path.name] = os.stat(tmp)   # kept by rename
            for folder, entries in by_folder.items():
                fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{MANIFEST}.", suffix=".tmp")
                staged.append((tmp, folder / MANIFEST))
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    fh.write(_manifest_text(folder, entries, guard))
        mask = os.umask(0)
        os.umask(mask)
        for tmp, _ in staged:                 # mkstemp makes 0600 files; give the usual mode
            os.chmod(tmp, 0o666 & ~mask)
        for tmp, path in staged:
            old = None
            if os.path.lexists(path):         # kept aside until every rename has succeeded
                old = f"{tmp}.old"
                os.replace(path, old)
            done.append((path, old))
            os.replace(tmp, path)
    except BaseException:
        for path, old in reversed(done):      # undo the renames, newest first
            try:
                if old is not None:
                    os.replace(old, path)     # the file that was there (over the new one, if any)
                elif os.path.lexists(path):
                    os.unlink(path)           # a new file
            except OSError:
                pass
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for d in sorted(set(created), key=lambda d: len(d.parts), reverse=True):   # folders made here
            try:
                d.rmdir()
            except OSError:
                pass
        raise
    for _, old in done:
        if old is not None:
            os.unlink(old)
    if guard is not None:
        for _, path in staged:
            guard.written.setdefault(path.parent, set()).add(path.name)
    return [path for _, path in staged[:len(files)]]
