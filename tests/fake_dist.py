"""A plug-in distribution for tests: a ``NAME-0.1.dist-info`` folder whose entry points importlib.metadata finds
when ``folder`` is on the path (no pip install, nothing left in the environment)."""

from pathlib import Path


def write_dist_info(folder: Path, name: str, entry_points: dict[str, list[str]]) -> Path:
    """``folder/NAME-0.1.dist-info`` with METADATA and ``entry_points``: group -> ["key = module:Class", ...]."""
    info = Path(folder) / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("".join(f"[{g}]\n" + "".join(f"{e}\n" for e in eps)
                                                   for g, eps in entry_points.items()))
    return info
