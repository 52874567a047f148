"""Run a benchmark's measuring half in a fresh process of one source tree (base or this).

A child runs ``script`` as a file (so its own folder, not the repository, is
``sys.path[0]``) with the tree's packages first on ``PYTHONPATH`` (``_tree_path`` of
``bench_session_transport``: links named as the packages are imported) and this
repository after them (its ``benchmarks`` and ``tests`` helpers). The child prints one
JSON object as its last line, with ``"drivers"``: the ``exokit_drivers`` file it
imported, which is checked to lie in the tree asked for.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from benchmarks.bench_session_transport import _tree_path

ROOT = Path(__file__).resolve().parents[1]


def run_in_tree(script: str, tree: Path | None, args: list[str]) -> dict[str, Any]:
    """The JSON result of ``python script *args`` run with ``tree``'s packages (None:
    this repository's)."""
    env = dict(os.environ)
    path = [str(ROOT)] if tree is None else [_tree_path(tree), str(ROOT)]
    env["PYTHONPATH"] = os.pathsep.join(path)
    out = subprocess.run(
        [sys.executable, script, *args], env=env, capture_output=True, text=True, check=True
    )
    res = json.loads(out.stdout.strip().splitlines()[-1])
    want = ROOT if tree is None else tree
    if not Path(res["drivers"]).resolve().is_relative_to(want.resolve()):
        raise RuntimeError(f"the run of {want} imported {res['drivers']}")
    return res
