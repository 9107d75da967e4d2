"""What each module loads when imported: the light layers stay light.

The CLI starts in a fraction of a second and worker processes stay small only while modules
that do not need torch, the Rust engine or rich never import them. One fresh interpreter per
row; the row fails naming every module it should not have loaded.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# module imported -> modules it must not load
LIGHT = {
    "cams.rotations": ("torch",),
    "cams.io": ("torch", "cams._geom", "trimesh"),
    "cams.objects": ("torch", "cams._geom", "cams.geometry"),
    "cams.objects.resolve": ("torch", "cams._geom", "cams.geometry"),
    "cams.motion": ("torch",),
    "cams.metrics": ("torch",),
    "cams.geometry.sampling": ("torch", "cams._geom"),
    "cli.main": ("torch", "cams._geom", "numpy", "scipy", "trimesh"),
    "cli.objects": ("numpy", "torch", "cams.objects", "rich"),
    "cli.score": ("numpy", "torch", "cams.metrics", "rich"),
    "cli.dataset": ("numpy", "torch", "cams.dataset", "rich"),
    "cams.dataset.storage": ("torch", "cams._geom", "cams.geometry"),
    "cli.geometry": ("numpy", "torch", "cams.geometry", "rich"),
    "cli.hand": ("numpy", "torch", "cams.hand", "rich"),
}


@pytest.mark.parametrize("module", sorted(LIGHT))
def test_a_light_module_loads_no_heavy_one(module):
    code = (
        f"import importlib, json, sys; importlib.import_module({module!r}); "
        f"print(json.dumps([m for m in {LIGHT[module]!r} if m in sys.modules]))"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout) == []
