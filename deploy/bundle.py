"""The robot model copied into an export folder, so that the folder deploys without the repository.

:func:`mjcf_files` lists the files an MJCF reads: itself, the files it ``<include>``s (recursively),
and the asset files of ``<mesh>``, ``<skin>``, ``<hfield>`` and ``<texture>`` elements, under the
``<compiler>``'s ``meshdir`` / ``texturedir`` / ``assetdir``, as MuJoCo resolves them.
:func:`bundle_robot` copies them into ``<export>/robot/``, keeping their places relative to each
other, and returns the MJCF's path relative to the export folder (what ``policy.json`` names).
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

from deploy.spec import DeployError

ROBOT_DIR = "robot"
"""The export folder's sub-folder holding the MJCF and its assets."""
TEXTURE_FILES = ("file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback")
"""The file attributes of a ``<texture>``."""
MESH_DIR_ELEMENTS = ("mesh", "skin", "hfield")
"""Elements whose ``file`` MuJoCo resolves under ``meshdir``."""


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise DeployError(f"robot MJCF {path} cannot be read: {e}") from e


def mjcf_files(mjcf: str | Path) -> list[Path]:
    """The files ``mjcf`` reads (see the module docstring), absolute, the MJCF first, each once."""
    main = Path(mjcf).resolve()
    base = main.parent  # MuJoCo resolves includes and asset directories against the main file's folder
    roots, files, todo = [], [main], [main]
    while todo:  # the main file and its includes
        root = _parse(todo.pop())
        roots.append(root)
        for inc in root.iter("include"):
            f = (base / inc.get("file", "")).resolve()
            if inc.get("file") and f not in files:
                files.append(f)
                todo.append(f)
    compiler: dict[str, str] = {}
    for root in roots:
        for c in root.iter("compiler"):
            compiler.update({k: v for k, v in c.attrib.items() if k in ("meshdir", "texturedir", "assetdir")})
    asset_dir = compiler.get("assetdir", "")
    mesh_dir = base / compiler.get("meshdir", asset_dir)
    tex_dir = base / compiler.get("texturedir", asset_dir)
    for root in roots:
        for tag in MESH_DIR_ELEMENTS:
            for e in root.iter(tag):
                if e.get("file"):
                    files.append((mesh_dir / e.get("file")).resolve())
        for e in root.iter("texture"):
            files += [(tex_dir / e.get(a)).resolve() for a in TEXTURE_FILES if e.get(a)]
    missing = [f for f in files if not f.is_file()]
    if missing:
        raise DeployError(f"robot MJCF {main} names {missing[0]}, which does not exist")
    return list(dict.fromkeys(files))


def bundle_robot(mjcf: str | Path, out_dir: str | Path) -> str:
    """Copy ``mjcf`` and the files it reads into ``out_dir/robot/`` (their relative places kept,
    rooted at the deepest folder holding them all); returns the MJCF's path relative to ``out_dir``
    (POSIX). An older ``robot/`` there is replaced."""
    files = mjcf_files(mjcf)
    root = Path(os.path.commonpath([str(f.parent) for f in files]))
    dst = Path(out_dir) / ROBOT_DIR
    if dst.exists():
        shutil.rmtree(dst)
    for f in files:
        target = dst / f.relative_to(root)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)
    return (Path(ROBOT_DIR) / files[0].relative_to(root)).as_posix()
