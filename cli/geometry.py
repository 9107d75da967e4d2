"""``cams geometry``: inspect meshes with the geometry engine."""

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from cli._options import JsonOpt, SeedOpt, ThreadsOpt

if TYPE_CHECKING:
    import numpy as np

    from cams.geometry import Mesh

# Only typer, the standard library and cli._options at module level: `cams --help` must not
# pay for numpy, rich tables, the Rust engine or torch. The command imports them when it runs.
app = typer.Typer(help="Inspect meshes with the geometry engine.", no_args_is_help=True)

#: Most query points per mesh (count): a point, its results and the engine's scratch take about
#: 200 bytes, so this bound keeps one mesh's run near 2 GB (10 billion points asked for 2 TB).
MAX_POINTS = 10_000_000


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
    build_seconds: float
    mesh_bytes: int
    winding_tree_seconds: float
    winding_tree_bytes: int


def _inspect(name: str, mesh: "Mesh", points: "np.ndarray") -> MeshReport:
    import numpy as np

    distance, rate = {}, {}
    for sign in ("pseudonormal", "winding"):
        if sign == "winding":
            # Built on the first winding query; built here so the rate is the query's alone.
            mesh.prepare_winding()
        start = time.perf_counter()
        distance[sign] = mesh.signed_distance(points, sign=sign).distance
        rate[sign] = len(points) / (time.perf_counter() - start)
    pseudo, winding = distance["pseudonormal"], distance["winding"]
    stats = mesh.build_stats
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
        build_seconds=stats.seconds,
        mesh_bytes=stats.bytes,
        winding_tree_seconds=stats.winding_seconds or 0.0,
        winding_tree_bytes=stats.winding_bytes,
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
    points: Annotated[
        int,
        typer.Option(
            help=f"Query points per mesh (at most {MAX_POINTS:,}).", min=1, max=MAX_POINTS
        ),
    ] = 100_000,
    seed: SeedOpt = 0,
    threads: ThreadsOpt = 0,
    as_json: JsonOpt = False,
) -> None:
    """Load meshes and print their signed-distance statistics (negative inside).

    Half the query points are uniform in the bounding box grown by 20%, half within 2 cm of the
    surface. Both sign modes run on the same points; their agreement is a check of the mesh's
    quality. Also shown: the engine's build time and memory, for the mesh and for its
    winding-number tree (which only the winding sign needs).
    """
    import numpy as np
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    from cams.assets import builtin_meshes
    from cams.geometry import Mesh, num_threads, set_num_threads
    from cams.geometry.sampling import sample_query_points
    from cli._console import plain

    out, err = Console(), Console(stderr=True)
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
            query = sample_query_points(mesh.vertices, mesh.faces, points, rng)
            rows.append(_inspect(name, mesh, query))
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
            plain(Path(r.mesh).stem),  # a file name, not markup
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
    build = Table(title="Engine build: the mesh (all PN needs), then its winding-number tree (WN)")
    build.add_column("mesh", no_wrap=True)
    for column in ("faces", "build ms", "MiB", "B/face", "WN tree ms", "WN tree MiB"):
        build.add_column(column, justify="right")
    for r in rows:
        build.add_row(
            plain(Path(r.mesh).stem),
            f"{r.faces:,}",
            f"{1e3 * r.build_seconds:,.1f}",
            f"{r.mesh_bytes / 2**20:,.2f}",
            f"{r.mesh_bytes / r.faces:,.0f}",
            f"{1e3 * r.winding_tree_seconds:,.1f}",
            f"{r.winding_tree_bytes / 2**20:,.2f}",
        )
    out.print(build)
    out.print(
        "Heap the engine holds (Python's copies of the input not counted); times are the "
        "engine's own, file reading excluded.",
        style="dim",
    )
