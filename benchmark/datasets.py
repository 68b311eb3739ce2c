"""Dataset registry: the CityFlow scenarios shipped in ``datasets/``, with checksums, and the
datasets a user's task file declares.

Each shipped dataset is a CityFlow roadnet plus flow file copied byte for byte from a public
source (see the PROVENANCE.md beside each). Files are verified by sha256 whenever they are
loaded, so a silently edited or truncated file is caught before it can change a result.

A user's dataset (:mod:`benchmark.userdata`: a CityFlow folder or a native SUMO scenario
declared under ``datasets:`` in a task file) joins :data:`USER_DATASETS` when that file is
loaded; :func:`get_dataset` and :func:`all_datasets` see both, :data:`DATASETS` stays the
shipped registry only. Its checksums are recorded on its first build (in the task file's lock
file) and verified on every build after, as a shipped dataset's are.
"""

from __future__ import annotations

import difflib
import fcntl
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Root of the repository's embedded data (``<repo>/datasets``).
DATA_ROOT = Path(__file__).resolve().parent.parent / "datasets"


class DatasetError(RuntimeError):
    """A dataset is unknown, missing or fails its checksum."""


@dataclass(frozen=True)
class DatasetSpec:
    """One CityFlow scenario.

    Attributes:
        id: Short identifier used in tasks.yaml (``hz1`` ...).
        paper_name: Name of the dataset in the PS-AIRL paper (``HZ-1`` ...), or "" if none.
        folder: Folder below ``datasets/``.
        roadnet: File name of the CityFlow roadnet inside ``folder``.
        flow: File name of the CityFlow flow inside ``folder``.
        sha256: Expected sha256 per file name.
        description: One line for listings.
        source: Short credit line (full detail in the folder's PROVENANCE.md).
        simulator: ``"sumo"`` (CityFlow files converted to SUMO), or ``"toy"``: ``roadnet`` is
            a toy network and ``flow`` a SUMO route file, simulated by the pure-numpy test
            double :mod:`benchmark.env.toy` (never a benchmark result).
        format: What the files are: ``"cityflow"`` (roadnet + flow, converted by
            :mod:`benchmark.convert`) or ``"sumo"`` (a native SUMO scenario: ``roadnet`` is
            the net, ``flow`` the first route file; :mod:`benchmark.native`).
        root: Absolute folder the file names are relative to; "" for a shipped dataset
            (``datasets/<folder>``).
        routes: A native SUMO scenario's further route files, after ``flow``.
        additional: A native SUMO scenario's additional files (vehicle types, detectors,
            signal programs ...), loaded in this order by every simulation.
        signals: A native SUMO scenario's signal program file ("" for the net's own), loaded
            after ``additional`` so its programs are the ones that run.
        declared_in: ``file:line`` of a user's declaration ("" for a shipped dataset).
        lock_file: Where a user's dataset records its checksums on first build ("": nowhere,
            e.g. a folder given directly to ``scenarios PATH``; then nothing is pinned).
    """

    id: str
    paper_name: str
    folder: str
    roadnet: str
    flow: str
    sha256: dict[str, str] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    simulator: str = "sumo"
    format: str = "cityflow"
    root: str = ""
    routes: tuple[str, ...] = ()
    additional: tuple[str, ...] = ()
    signals: str = ""
    declared_in: str = ""
    lock_file: str = ""

    @property
    def user(self) -> bool:
        """True for a dataset declared in a task file (not shipped with the benchmark)."""
        return bool(self.root)

    @property
    def path(self) -> Path:
        """Absolute folder of the dataset."""
        return Path(self.root) if self.root else DATA_ROOT / self.folder

    def file_names(self) -> list[str]:
        """Every input file, relative to :attr:`path`, in load order (net or roadnet first)."""
        names = [self.roadnet, self.flow, *self.routes, *self.additional]
        return names + ([self.signals] if self.signals else [])

    def to_manifest(self) -> dict[str, Any]:
        """What a run's manifest records of its dataset: id, format, where it was read from
        (absolute paths), its checksums and, for a user's dataset, its declaration."""
        return {"id": self.id, "format": self.format, "user": self.user,
                "source": str((self.path / self.roadnet).resolve().parent),
                "files": {n: str((self.path / n).resolve()) for n in self.file_names()},
                "sha256": {n: sha256_file(self.path / n) for n in self.file_names()},
                "declared_in": self.declared_in or None}

    @property
    def roadnet_path(self) -> Path:
        """Absolute path of the roadnet file."""
        return self.path / self.roadnet

    @property
    def flow_path(self) -> Path:
        """Absolute path of the flow file."""
        return self.path / self.flow

    def verify(self) -> dict[str, str]:
        """Check every file against its recorded sha256.

        Returns:
            The mapping file name -> sha256 actually read (equal to ``self.sha256``).

        Raises:
            DatasetError: if a file is missing or its checksum differs, naming the file, both
                hashes and what to do.
        """
        if self.user:
            return _verify_user(self)
        seen: dict[str, str] = {}
        for name, expected in self.sha256.items():
            p = self.path / name
            if not p.is_file():
                raise DatasetError(
                    f"dataset {self.id!r}: file {p} is missing. Restore it from git "
                    f"(`git checkout -- {p.relative_to(DATA_ROOT.parent)}`)."
                )
            got = sha256_file(p)
            if got != expected:
                raise DatasetError(
                    f"dataset {self.id!r}: checksum mismatch for {p}: expected sha256 "
                    f"{expected}, got {got}. The file was changed or corrupted; restore it "
                    f"from git, or if the change is intended register the new hash in "
                    f"benchmark/datasets.py and document it in the PROVENANCE.md."
                )
            seen[name] = got
        return seen


def sha256_file(path: Path) -> str:
    """Return the hex sha256 of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


_HZ_ROADNET = "6edf9fa0b570ba97a4d2993bc42615d71cc90c07f49766039b003673225be30f"
_HZ_SOURCE = "TSCC 2019 (traffic-signal-control/sample-code), Hangzhou real flow"

DATASETS: dict[str, DatasetSpec] = {
    d.id: d
    for d in [
        DatasetSpec(
            "hz1", "HZ-1", "hz1", "roadnet.json", "flow.json",
            {"roadnet.json": _HZ_ROADNET,
             "flow.json": "dba9fcf9fbcc2552adbdb9dfe265de22bddfa143120d33c59c0b7f3c19da36ba"},
            "Hangzhou bc-tyc, one signalised 4-way intersection, 1 h, 1848 vehicles",
            _HZ_SOURCE,
        ),
        DatasetSpec(
            "hz2", "HZ-2", "hz2", "roadnet.json", "flow.json",
            {"roadnet.json": _HZ_ROADNET,
             "flow.json": "871b44820891762749c2e438fbb0a27009034c3cfbd0a5fb667e5426d668f439"},
            "Hangzhou sb-sx, one signalised 4-way intersection, 1 h, 1671 vehicles",
            _HZ_SOURCE,
        ),
        DatasetSpec(
            "hz3", "HZ-3", "hz3", "roadnet.json", "flow.json",
            {"roadnet.json": _HZ_ROADNET,
             "flow.json": "7eae02809ebfd72624dc4fb29edd1f52d1c346c3c2e937a74a1008b36b86f413"},
            "Hangzhou kn-hz, one signalised 4-way intersection, 1 h, 827 vehicles",
            _HZ_SOURCE,
        ),
        DatasetSpec(
            "gd", "GD", "gd", "roadnet_4_4.json", "anon_4_4_hangzhou_real.json",
            {"roadnet_4_4.json":
                 "11e2fe89f632e43e81f56ea87a308d544b66f9c5af8a410e16149668d6d376c1",
             "anon_4_4_hangzhou_real.json":
                 "595a6140e6649efe5be1b274eb8b03e8c4029e517c9ac2ad53c9ea556a414213"},
            "Gudang, Hangzhou, 4x4 network with 16 signals, 1 h, 2983 vehicles",
            "CoLight (wingsweihua/colight), Gudang real flow",
        ),
        DatasetSpec(
            "la", "LA", "la", "roadnet_LA.json", "LA.json",
            {"roadnet_LA.json":
                 "2a354ef909c5ac8b9ee24770afc62058f2e2ee9733d6492a61eeaef5f2d81c92",
             "LA.json": "60d00b06111d63530302f2b401cd753686d73f8c44e0c30434bfc14295520180"},
            "Lankershim Blvd, Los Angeles, 1x4 arterial (18 nodes), 32 min, 2203 vehicles",
            "PressLight-era LA 1x4 scenario from NGSIM Lankershim entries",
        ),
        DatasetSpec(
            # The same net and files as "la" (same hashes, so the same SUMO build key): a
            # dataset of its own so its tasks (expert "ngsim", real NGSIM trajectories) are
            # told apart from the simulated-expert LA task in selections and reports.
            "la-ngsim", "", "la", "roadnet_LA.json", "LA.json",
            {"roadnet_LA.json":
                 "2a354ef909c5ac8b9ee24770afc62058f2e2ee9733d6492a61eeaef5f2d81c92",
             "LA.json": "60d00b06111d63530302f2b401cd753686d73f8c44e0c30434bfc14295520180"},
            "Lankershim Blvd LA 1x4 net with the real NGSIM trajectories "
            "(file via LEARNSIM_NGSIM_CSV)",
            "NGSIM Lankershim (U.S. DOT) on the PressLight-era LA 1x4 net",
        ),
        # Two more scenarios of the HZ release, for the generalization protocol (issue #26;
        # not in the paper): the same roadnet as HZ-1..3 (byte-identical), new demand.
        DatasetSpec(
            "hz-bctyc08", "", "hz-bctyc08", "roadnet.json", "flow.json",
            {"roadnet.json": _HZ_ROADNET,
             "flow.json": "f0f661400a069b93035008b9f0d7a49c9b1294bbf0d986a1b1ccba296dcbc4be"},
            "Hangzhou bc-tyc (HZ-1's site) 08:00-09:00, one signalised 4-way intersection, "
            "1 h, 2231 vehicles",
            _HZ_SOURCE,
        ),
        DatasetSpec(
            "hz-qcyn07", "", "hz-qcyn07", "roadnet.json", "flow.json",
            {"roadnet.json": _HZ_ROADNET,
             "flow.json": "28ba4e55bb80ac9e34ad35c80044c5a6c294d9b2c696529bfe1cbff3664136bc"},
            "Hangzhou qc-yn 07:00-08:00, one signalised 4-way intersection, 1 h, 1289 vehicles",
            _HZ_SOURCE,
        ),
        DatasetSpec(
            "tiny", "", "tiny", "roadnet.json", "flow.json",
            {"roadnet.json": "63315acb4b8ec030f5a78f6a746804d629d27b73dd881c82d2a393852c4d90e5",
             "flow.json": "bc56ff3c66448ad94236db7bb2ae62184a1e2a4d90ac4b371fbc19563262f298"},
            "Synthetic 1x1 test scenario (this project), 4 min, 80 vehicles",
            "LearnSim Bench (synthetic, benchmark/synthetic.py)",
        ),
        DatasetSpec(
            # Not a benchmark dataset: the scenario of the toy simulation, a test double
            # (benchmark/env/toy.py) that lets the contract suite run without SUMO.
            "toy", "", "toy", "network.json", "routes.rou.xml",
            {"network.json": "53db778d3124dd6d86618e139fd1c8809fd3b7f07db817db7fe321eaf81a9626",
             "routes.rou.xml":
                 "770ec57c0c48fe1c237dad14facdd994447e9d503a08c2c05e9d3c134ae29468"},
            "Synthetic 3-edge chain for the toy simulation (tests only, no SUMO), 30 vehicles",
            "LearnSim Bench (synthetic, datasets/toy/PROVENANCE.md)",
            simulator="toy",
        ),
    ]
}


#: Datasets declared by the task files loaded in this process (id -> spec); filled by
#: :func:`register_user_dataset` when a task file with ``datasets:`` is loaded. A worker
#: process loads its run's task file first, so it sees the same declarations.
USER_DATASETS: dict[str, DatasetSpec] = {}


def register_user_dataset(spec: DatasetSpec) -> None:
    """Make a user's dataset known to :func:`get_dataset` (a later declaration of the same
    id, from the task file loaded last, replaces an earlier one).

    Raises:
        DatasetError: if the id is a shipped dataset's.
    """
    if spec.id in DATASETS:
        raise DatasetError(f"dataset id {spec.id!r} is a shipped dataset's; give yours "
                           "another id")
    USER_DATASETS[spec.id] = spec


def all_datasets() -> dict[str, DatasetSpec]:
    """The shipped datasets, then the user's (in declaration order)."""
    return {**DATASETS, **USER_DATASETS}


def find_dataset(dataset_id: str) -> DatasetSpec | None:
    """A shipped or user dataset by id, or None."""
    return DATASETS.get(dataset_id) or USER_DATASETS.get(dataset_id)


def get_dataset(dataset_id: str) -> DatasetSpec:
    """Look up a dataset by id, with a "did you mean" hint.

    Raises:
        DatasetError: for an unknown id.
    """
    found = find_dataset(dataset_id)
    if found is not None:
        return found
    known = list(all_datasets())
    close = difflib.get_close_matches(dataset_id, known, n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise DatasetError(
        f"unknown dataset {dataset_id!r}.{hint} Known datasets: "
        f"{', '.join(known)}. A dataset of your own is declared under `datasets:` in a "
        f"task file (README, \"Adding a scenario\"), or built directly with "
        f"`python -m benchmark scenarios PATH --build`."
    )


def _read_lock(f: Any, lock: Path) -> dict[str, Any]:
    f.seek(0)
    text = f.read()
    if not text.strip():
        return {"schema": 1, "datasets": {}}
    try:
        data = json.loads(text)
        if not isinstance(data.get("datasets"), dict):
            raise ValueError("no 'datasets' mapping")
    except (ValueError, AttributeError) as exc:
        raise DatasetError(f"{lock}: not a LearnSim Bench lock file ({exc}); delete it and "
                           "the next build records every dataset's checksums anew") from None
    return data


def _verify_user(spec: DatasetSpec) -> dict[str, str]:
    """Check a user's dataset against its pinned or recorded checksums; record them on its
    first build (in its lock file). Files added to a declaration are recorded when first
    seen; a recorded file whose content changed is an error.

    Returns:
        File name (relative to the dataset's folder) -> sha256 read.

    Raises:
        DatasetError: for a missing file or a checksum that differs, naming the file, both
            hashes and what to do.
    """
    got: dict[str, str] = {}
    for name in spec.file_names():
        p = spec.path / name
        if not p.is_file():
            raise DatasetError(f"dataset {spec.id!r} ({spec.declared_in}): file {p} is missing")
        got[name] = sha256_file(p)
    if spec.sha256:
        for name, expected in spec.sha256.items():
            if got.get(name) != expected:
                raise DatasetError(
                    f"dataset {spec.id!r}: checksum mismatch for {spec.path / name}: the "
                    f"declaration ({spec.declared_in}) pins sha256 {expected}, the file has "
                    f"{got.get(name)}. Restore the file, or if the change is intended write "
                    f"the new hash into the declaration.")
        return got
    if not spec.lock_file:
        return got
    lock = Path(spec.lock_file)
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise DatasetError(
            f"dataset {spec.id!r}: cannot open its lock file {lock} to record or verify its "
            f"checksums ({exc.strerror or exc}); make the folder of the task file writable, "
            f"or pin the checksums with sha256: {{FILE: HASH}} in the declaration "
            f"({spec.declared_in})") from None
    with os.fdopen(fd, "r+", encoding="utf-8") as f:
        fcntl.flock(f, fcntl.LOCK_EX)  # parallel workers may build the same dataset
        data = _read_lock(f, lock)
        entry = data["datasets"].get(spec.id)
        recorded: dict[str, str] = dict(entry["sha256"]) if entry else {}
        for name, sha in got.items():
            if name in recorded and recorded[name] != sha:
                raise DatasetError(
                    f"dataset {spec.id!r}: checksum mismatch for {spec.path / name}: its "
                    f"first build recorded sha256 {recorded[name]} in {lock}, the file now "
                    f"has {sha}. The file was changed or corrupted: restore it, or if the "
                    f"change is intended delete the {spec.id!r} entry of {lock.name} and the "
                    f"next build records the new checksums (earlier results were made from "
                    f"the old file).")
        if recorded != got:
            data["datasets"][spec.id] = {
                "format": spec.format, "sha256": got,
                "recorded": (entry or {}).get("recorded")
                or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            f.seek(0)
            f.truncate()
            f.write(json.dumps(data, indent=1, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())
    return got

