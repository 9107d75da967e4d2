"""``cams sim``: replay one motion in the physics simulator and show what the object did.

Only typer and the CLI's helpers are imported here; MuJoCo, CoACD, torch and the renderer are
imported when the command runs.
"""

from pathlib import Path
from typing import Annotated

import typer

from cli._console import plain, print_error
from cli._options import FpsOpt, ManoDirOpt

#: Exit status on bad input (as click's usage errors).
_EXIT_BAD_INPUT = 2


def sim(
    motion_path: Annotated[
        Path, typer.Argument(metavar="MOTION", help="A motion file (.npz).", show_default=False)
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Write the replay as a motion file (the hand as given, the object as "
            "simulated), with its PNG filmstrip, to this .npz path.",
        ),
    ] = None,
    video: Annotated[
        Path | None,
        typer.Option(
            "--video",
            help="Write the simulated replay as an animated GIF (rendered headless by "
            "cams.viz) to this .gif path.",
        ),
    ] = None,
    fps: FpsOpt = None,
    mano_dir: ManoDirOpt = None,
) -> None:
    """Replay MOTION in MuJoCo with the object free (cams.simulation) and print, per stage
    end, how far the simulated object is from the motion's: the task joints (radians), the
    root (mm, degrees); then whether it succeeded. Needs the extra: pip install 'cams[sim]'.
    """
    for path, suffix in ((out, ".npz"), (video, ".gif")):
        if path is not None and path.suffix.lower() != suffix:
            print_error(f"{str(path)!r} must end in {suffix}")
            raise typer.Exit(_EXIT_BAD_INPUT)
        if path is not None and path.is_dir():
            print_error(f"cannot write {str(path)!r}: it is a folder")
            raise typer.Exit(_EXIT_BAD_INPUT)
    from dataclasses import replace

    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from cams.io.atomic import write_bytes_atomic
    from cams.motion import load_motion, motion_bytes
    from cams.simulation import SimSettings, simulate_motion

    motion = load_motion(motion_path)
    settings = SimSettings() if fps is None else SimSettings(fps=fps)
    result = simulate_motion(motion, settings, mano_dir)
    table = Table(title=f"{motion_path.name}: the simulated object against the motion's")
    for column in ("stage", "end frame", "joint error (rad)", "root (mm)", "root (deg)"):
        table.add_column(column, justify="left" if column == "stage" else "right")
    for k, end in enumerate(result.stage_ends):
        table.add_row(
            plain(motion.stage_names[k] if k < len(motion.stage_names) else str(k)),
            str(end),
            f"{result.joint_errors[k]:.3f}" if result.joint_errors else "-",
            f"{1000 * result.root_position_errors[k]:.1f}",
            f"{result.root_rotation_errors[k]:.1f}",
        )
    console = Console()
    console.print(table)
    largest = result.max_joint_error
    console.print(
        f"approach displacement {1000 * result.approach_displacement:.1f} mm; "
        + ("" if largest is None else f"largest joint error {largest:.3f} rad; ")
        + ("[green]success[/green]" if result.success else "[red]failure[/red]")
    )
    if out is None and video is None:
        return
    obj = motion.object
    # MuJoCo's joint limits are soft: a joint pressed on its stop can sit a hair past it.
    lower = [obj.joint(name).lower for name in motion.joint_names]
    upper = [obj.joint(name).upper for name in motion.joint_names]
    joint_values = np.clip(result.joint_values, lower, upper)
    poses = []
    for t in range(motion.frames):
        values = dict(zip(motion.joint_names, joint_values[t], strict=True))
        poses.append(obj.part_poses(values, result.part_poses[t, 0]))
    simulated = replace(
        motion,
        part_poses=np.stack(poses),
        joint_values=joint_values,
        method=f"{motion.method}+sim",
    )
    if out is not None:
        from cams.viz.filmstrip import filmstrip
        from cams.viz.render import png_bytes

        write_bytes_atomic(out, motion_bytes(simulated))
        write_bytes_atomic(out.with_suffix(".png"), png_bytes(filmstrip(simulated)))
    if video is not None:
        from cams.viz.preview import gif_bytes

        write_bytes_atomic(video, gif_bytes(simulated))
