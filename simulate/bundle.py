"""A campaign's inputs by content: what a worker needs to run a draw, never a path of the
client's.

The client packs the model file's and the scenario's bytes, the generated folder (every file
its manifest lists) and, for workers of its own platform, the native loop it built; each part
is addressed by its SHA-256. A worker unpacks a bundle once into its own cache, under the
bundle's key, checks every hash, and loads from there: a worker in another folder, on another
machine or with another install prefix runs exactly the client's model, and a model edited
between two campaigns on the same cluster is another key, so nothing of the old one is reused.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from smcgen.bindings.runtime import check_generated
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.derive.robot import RobotModel
from smcgen.fileio.folder import MANIFEST

from smcgen import __version__, paths

from .scenario import Scenario, generic_scenario, load_scenario


def platform_tag() -> str:
    """Where a built native loop runs as built: the OS, the machine and the C library."""
    libc, version = platform.libc_ver()
    return f"{sys.platform}-{platform.machine()}-{libc}{version}"


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class Bundle:
    model_file: str  # the client's file name (it reaches the generated banners and the plant)
    model: bytes
    scenario: bytes | None  # None: the generic scenario
    generated: tuple[tuple[str, bytes], ...]  # every file of the generated folder, sorted
    library: tuple[str, bytes] | None  # (platform_tag(), the native loop's shared library)
    model_sha256: str
    scenario_sha256: str  # of the file; "generic:<digest of its content>" for the generic one
    code_sha256: str  # the folder's content address (its manifest's SHA-256)

    @property
    def key(self) -> str:
        # The library too: the native loop's source can change under one version (a
        # development install), and a cached loop of other code must not be loaded.
        lib = _sha(self.library[1]) if self.library is not None else "none"
        return _sha(f"{__version__} {self.model_sha256} {self.scenario_sha256} "
                    f"{self.code_sha256} {lib}".encode())[:24]

    @property
    def hashes(self) -> dict[str, str]:
        """What every row records, and what the client checks it against."""
        return {"model_sha256": self.model_sha256, "scenario_sha256": self.scenario_sha256,
                "code_sha256": self.code_sha256}


def pack(model: RobotModel, scenario: Scenario, generated: Path, library: Path | None) -> Bundle:
    """The client's side: the inputs of `model`'s campaign, checked and read once."""
    generated = generated.resolve()
    code = check_generated(model, generated)  # refused here if it is not the model's
    listed = [line.split(None, 1)[1].strip() for line in
              (generated / MANIFEST).read_text().splitlines()
              if line and not line.startswith("#")]
    files = tuple(sorted((name, (generated / name).read_bytes())
                         for name in [*listed, MANIFEST]))
    model_bytes = Path(model.path).read_bytes()
    if _sha(model_bytes) != model.sha256:
        raise ModelError(model.path, "(file)", "changed while the campaign started: run again")
    scen = Path(scenario.path).read_bytes() if scenario.path else None
    lib = (platform_tag(), library.read_bytes()) if library is not None else None
    return Bundle(model_file=Path(model.path).name, model=model_bytes, scenario=scen,
                  generated=files, library=lib, model_sha256=model.sha256,
                  scenario_sha256=_sha(scen) if scen is not None
                  else f"generic:{scenario.digest()}",
                  code_sha256=code)


@dataclass(frozen=True)
class Unpacked:
    model: RobotModel
    scenario: Scenario
    generated: Path
    library: Path | None  # None: build it here (another platform)


def unpack(bundle: Bundle) -> Unpacked:
    """The worker's side: the bundle in this machine's cache (written once, atomically, under
    its key), every hash checked against what the client computed."""
    home = paths.cache_part("campaign") / bundle.key
    if not home.is_dir():
        home.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{bundle.key}.", dir=home.parent))
        try:
            (tmp / bundle.model_file).write_bytes(bundle.model)
            if bundle.scenario is not None:
                (tmp / "scenario.toml").write_bytes(bundle.scenario)
            (tmp / "generated").mkdir()
            for name, data in bundle.generated:
                (tmp / "generated" / name).write_bytes(data)
            if bundle.library is not None and bundle.library[0] == platform_tag():
                (tmp / "loop.so").write_bytes(bundle.library[1])
            os.rename(tmp, home)  # another process may have won: theirs is the same content
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if not home.is_dir():
                raise
    model = load_model(home / bundle.model_file)
    if model.sha256 != bundle.model_sha256:
        raise ModelError(str(home), "(bundle)", "the unpacked model is not the client's: clear "
                         "the cache (smcgen cache --clear) on this worker")
    if bundle.scenario is None:
        scenario = generic_scenario(model)
        if f"generic:{scenario.digest()}" != bundle.scenario_sha256:
            raise ModelError(str(home), "(bundle)", "this worker's generic scenario is not the "
                             "client's: install the same smcgen on both")
    else:
        scen_path = home / "scenario.toml"
        if _sha(scen_path.read_bytes()) != bundle.scenario_sha256:
            raise ModelError(str(scen_path), "(bundle)", "not the client's scenario: clear the "
                             "cache (smcgen cache --clear) on this worker")
        scenario = load_scenario(model, scen_path)
    check_generated(model, home / "generated")
    lib = home / "loop.so"
    return Unpacked(model, scenario, home / "generated", lib if lib.is_file() else None)
