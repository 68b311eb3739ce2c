"""Dataset registry: the CityFlow scenarios shipped in ``datasets/``, with checksums.

Each dataset is a CityFlow roadnet plus flow file copied byte for byte from a public source
(see the PROVENANCE.md beside each). Files are verified by sha256 whenever they are loaded, so
a silently edited or truncated file is caught before it can change a result.
"""

from __future__ import annotations

import difflib
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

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

    @property
    def path(self) -> Path:
        """Absolute folder of the dataset."""
        return DATA_ROOT / self.folder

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


def get_dataset(dataset_id: str) -> DatasetSpec:
    """Look up a dataset by id, with a "did you mean" hint.

    Raises:
        DatasetError: for an unknown id.
    """
    try:
        return DATASETS[dataset_id]
    except KeyError:
        close = difflib.get_close_matches(dataset_id, list(DATASETS), n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise DatasetError(
            f"unknown dataset {dataset_id!r}.{hint} Known datasets: "
            f"{', '.join(DATASETS)}."
        ) from None
