"""Pack the BOP crane system into an SSP 1.0 archive.

The archive holds ``SystemStructure.ssd`` at its root and, under
``resources/``, the two FMUs (``deck_motion.fmu``, ``bopcrane.fmu``) and the
parameter sets ``<condition>_<heading>.ssv`` (MODEL.md section 8).

The zip is deterministic: fixed entry order, fixed time stamps and
permissions, so that packing the same inputs twice gives identical bytes.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path

__all__ = ["SSP_NAME", "PARAMETER_SETS", "SOURCE_DIR", "pack_ssp", "validate_ssp"]

#: Directory holding the SSD and SSV sources.
SOURCE_DIR = Path(__file__).resolve().parent

#: File name of the packed system.
SSP_NAME = "BOPCrane.ssp"

#: Names of the parameter sets, in the order the SSD binds them.
PARAMETER_SETS = tuple(f"{c}_{h}" for c in ("operational", "survival") for h in (0, 45, 90))

#: Component name -> file name of its FMU under ``resources/``.
FMU_FILES = {"deck_motion": "deck_motion.fmu", "bopcrane": "bopcrane.fmu"}

# 1980-01-01, the earliest time a zip entry can carry.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


class SspPackError(ValueError):
    """The inputs of :func:`pack_ssp` are unusable."""


def _entry(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_ZIP_EPOCH)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    info.create_system = 3  # unix, independent of the packing host
    return info


def pack_ssp(out_dir: Path, fmus: dict[str, Path], *, validate: bool = True) -> Path:
    """Write ``out_dir/BOPCrane.ssp``.

    Parameters
    ----------
    out_dir : Path
        Output directory, created if missing.
    fmus : dict[str, Path]
        ``{"deck_motion": path, "bopcrane": path}``, as returned by
        ``bopcrane_fmu.build.build_all``. Both keys are required; any other
        key is an error.
    validate : bool, keyword-only
        Validate the written archive against the SSP 1.0 XSD (FMPy's copy).

    Returns
    -------
    Path
        The path of the archive.

    Raises
    ------
    SspPackError
        A key is missing or unknown, or an FMU file does not exist.
    """
    fmus = dict(fmus)
    missing = sorted(set(FMU_FILES) - set(fmus))
    unknown = sorted(set(fmus) - set(FMU_FILES))
    if missing or unknown:
        raise SspPackError(
            f"fmus: expected keys {sorted(FMU_FILES)}, missing {missing}, unknown {unknown}"
        )
    for key, path in fmus.items():
        if not Path(path).is_file():
            raise SspPackError(f"fmus[{key!r}]: no such file: {path}")

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / SSP_NAME

    members: list[tuple[str, Path]] = [("SystemStructure.ssd", SOURCE_DIR / "SystemStructure.ssd")]
    members += [(f"resources/{FMU_FILES[k]}", Path(fmus[k])) for k in sorted(FMU_FILES)]
    members += [(f"resources/{name}.ssv", SOURCE_DIR / f"{name}.ssv") for name in PARAMETER_SETS]

    fd, tmp = tempfile.mkstemp(prefix=".BOPCrane.", suffix=".ssp.tmp", dir=out_dir)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w") as zf:
            for arcname, src in members:
                zf.writestr(_entry(arcname), Path(src).read_bytes())
        if validate:
            validate_ssp(Path(tmp))
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def validate_ssp(ssp_path: Path) -> None:
    """Validate the SSD and every bound SSV of ``ssp_path`` against the SSP 1.0 XSD.

    Also checks that every resource the SSD refers to is in the archive.

    Raises
    ------
    SspPackError
        With the schema messages, or naming the missing resource.
    """
    from fmpy.ssp.ssd import find_components, read_ssd

    try:
        ssd = read_ssd(str(ssp_path), validate=True)  # validates the bound .ssv too
    except Exception as exc:  # fmpy raises a bare Exception with the schema log
        raise SspPackError(f"{ssp_path}: {exc}") from exc
    with zipfile.ZipFile(ssp_path) as zf:
        names = set(zf.namelist())
    for comp in find_components(ssd.system):
        if comp.source not in names:
            raise SspPackError(f"{ssp_path}: component {comp.name!r}: source {comp.source!r} not in archive")
