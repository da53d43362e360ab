"""tox plugin: skip an environment, with the reason, when no CPU build of torch can be installed for it.

Our constraints pin ``torch==<version>+cpu``. That wheel exists here for some interpreters only (Python 3.11 on the
build machines); anywhere else pip would fail, or a looser pin would pull a multi-GB CUDA build. Rather than fail,
an environment whose interpreter has no such wheel in pip's find-links folders is reported as skipped.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from tox.plugin import impl
from tox.tox_env.errors import Skip

ROOT = Path(__file__).parent


def _torch_pin() -> str | None:
    for line in (ROOT / "constraints" / "cpu.txt").read_text().splitlines():
        match = re.match(r"\s*torch\s*==\s*([^\s#]+)", line)
        if match:
            return match.group(1)
    return None


def _find_links() -> list[Path]:
    folders = os.environ.get("PIP_FIND_LINKS", "").split()
    return [Path(f.removeprefix("file://")) for f in folders if not f.startswith(("http://", "https://"))]


@impl
def tox_on_install(tox_env: Any, arguments: Any, section: str, of_type: str) -> None:
    pin = _torch_pin()
    base_python = getattr(tox_env, "base_python", None)
    if pin is None or base_python is None or "PIP_CONSTRAINT" not in tox_env.conf["setenv"]:
        return
    tag = f"cp{base_python.version_info.major}{base_python.version_info.minor}"
    pattern = f"torch-{pin}-{tag}-{tag}-*.whl"
    if not any(any(folder.glob(pattern)) for folder in _find_links() if folder.is_dir()):
        raise Skip(f"no CPU torch wheel {pattern} in PIP_FIND_LINKS ({os.environ.get('PIP_FIND_LINKS', 'unset')})")
