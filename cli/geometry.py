"""``cams geometry``: inspect meshes with the geometry engine."""

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from cams.assets import builtin_meshes
from cams.geometry import Mesh, num_threads, set_num_threads
from cli._options import JsonOpt, SeedOpt, ThreadsOpt

app = typer.Typer(help="Inspect meshes with the geometry engine.", no_args_is_help=True)
out = Console()
err = Console(stderr=True)


def _sample_points(mesh: Mesh, count: int, rng: np.random.Generator) -> np.ndarray:
    """Half uniform in the bounding box grown by 20%, half within 2 cm of the surface."""
    lo, hi = mesh.bounds
    pad = 0.2 * float((hi - lo).max())
    uniform = rng.uniform(lo - pad, hi + pad, size=(count - count // 2, 3))
    triangles = mesh.vertices[mesh.faces]
    areas = 0.5 * np.linalg.norm(
        np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
    )
    picked = triangles[rng.choice(len(triangles), size=count // 2, p=areas / areas.sum())]
    r = rng.random((count // 2, 2))
    r[r.sum(axis=1) > 1] = 1 - r[r.sum(axis=1) > 1]
    on_surface = (
        picked[:, 0]
        + r[:, :1] * (picked[:, 1] - picked[:, 0])
        + r[:, 1:] * (picked[:, 2] - picked[:, 0])
    )
    near = on_surface + rng.normal(scale=0.01, size=on_surface.shape)
    return np.concatenate([uniform, near])


@dataclass(frozen=True)
class MeshReport:
    """Signed-distance statistics of one mesh on a set of query points."""

    mesh: str
    vertices: int
    faces: int
    closed: bool
    oriented: bool
    volume_cm3: float
    points: int
    pseudonormal_inside_share: float
    winding_inside_share: float
    sign_agreement: float
    min_distance_mm: float
    median_abs_distance_mm: float
    max_distance_mm: float
    pseudonormal_points_per_s: float
    winding_points_per_s: float


def _inspect(name: str, mesh: Mesh, points: np.ndarray) -> MeshReport:
    distance, rate = {}, {}
    for sign in ("pseudonormal", "winding"):
        start = time.perf_counter()
        distance[sign] = mesh.signed_distance(points, sign=sign).distance
        rate[sign] = len(points) / (time.perf_counter() - start)
    pseudo, winding = distance["pseudonormal"], distance["winding"]
    return MeshReport(
        mesh=name,
        vertices=len(mesh.vertices),
        faces=len(mesh.faces),
        closed=mesh.is_closed,
        oriented=mesh.is_oriented,
        volume_cm3=mesh.volume * 1e6,
        points=len(points),
        pseudonormal_inside_share=float(np.mean(pseudo < 0)),
        winding_inside_share=float(np.mean(winding < 0)),
        sign_agreement=float(np.mean((pseudo < 0) == (winding < 0))),
        min_distance_mm=float(pseudo.min() * 1e3),
        median_abs_distance_mm=float(np.median(np.abs(pseudo)) * 1e3),
        max_distance_mm=float(pseudo.max() * 1e3),
        pseudonormal_points_per_s=rate["pseudonormal"],
        winding_points_per_s=rate["winding"],
    )


@app.command()
def inspect(
    meshes: Annotated[
        list[Path] | None,
        typer.Argument(
            help="Mesh files (OBJ, STL, PLY, GLB...). Default: the built-in laptop parts.",
            show_default=False,
        ),
    ] = None,
    points: Annotated[int, typer.Option(help="Query points per mesh.", min=1)] = 100_000,
    seed: SeedOpt = 0,
    threads: ThreadsOpt = 0,
    as_json: JsonOpt = False,
) -> None:
    """Load meshes and print their signed-distance statistics (negative inside).

    Half the query points are uniform in the bounding box grown by 20%, half near the surface.
    Both sign modes run on the same points; their agreement is a check of the mesh's quality.
    """
    set_num_threads(threads)
    if meshes:
        targets = {str(path): path for path in meshes}
    else:
        targets = {name: path for name, path in builtin_meshes().items()}
    loaded = {name: Mesh.load(path) for name, path in targets.items()}
    rows = []
    rng = np.random.default_rng(seed)
    with Progress(console=err, transient=True, disable=as_json) as progress:
        task = progress.add_task("signed distance", total=len(loaded))
        for name, mesh in loaded.items():
            rows.append(_inspect(name, mesh, _sample_points(mesh, points, rng)))
            progress.advance(task)
    if as_json:
        report = {"threads": num_threads(), "seed": seed, "meshes": [asdict(r) for r in rows]}
        out.print_json(json.dumps(report))
        return
    table = Table(
        title=f"Signed distance (negative inside), {points:,} points per mesh, "
        f"{num_threads()} thread(s)"
    )
    table.add_column("mesh", no_wrap=True)
    for column in ("faces", "closed", "inside %", "agree %", "min mm", "PN kpt/s", "WN kpt/s"):
        table.add_column(column, justify="right")
    for r in rows:
        table.add_row(
            Path(r.mesh).stem,
            f"{r.faces:,}",
            "yes" if r.closed else "no",
            f"{100 * r.pseudonormal_inside_share:.1f}",
            f"{100 * r.sign_agreement:.1f}",
            f"{r.min_distance_mm:.1f}",
            f"{r.pseudonormal_points_per_s / 1e3:,.0f}",
            f"{r.winding_points_per_s / 1e3:,.0f}",
        )
    out.print(table)
    out.print(
        "inside %: points with a negative pseudo-normal signed distance; agree %: points on "
        "which the pseudo-normal (PN) and winding-number (WN) signs agree. Open meshes have no "
        "well-defined inside; there the modes disagree and WN is the robust one.",
        style="dim",
    )
