"""``cams hand``: inspect the hand models."""

from pathlib import Path
from typing import Annotated

import typer

from cli._options import ManoDirOpt, SideOpt

# Only typer at module level: `cams --help` must not pay for torch, the engine or rich tables.
app = typer.Typer(help="Inspect the hand models.", no_args_is_help=True)


@app.command()
def inspect(
    model: Annotated[str, typer.Option(help="builtin (CC0, the default) or mano.")] = "builtin",
    side: SideOpt = "right",
    mano_dir: ManoDirOpt = None,
    png: Annotated[
        Path | None, typer.Option(help="Also render the hand open and in a fist to this PNG.")
    ] = None,
) -> None:
    """Load a hand model and print its size, closedness and fingertips."""
    import torch
    from rich.console import Console
    from rich.table import Table

    from cams.geometry import Mesh
    from cams.hand import FINGERS, create_hand_model
    from cams.hand.anatomy import fist_pose

    out = Console()
    hand = create_hand_model(model, side, mano_dir, dtype=torch.float64)
    rest = hand(torch.zeros(1, hand.pose_dim, dtype=torch.float64))
    mesh = Mesh(rest.vertices[0].numpy(), hand.faces.numpy())
    table = Table(title=f"{hand.label} hand ({hand.side})")
    table.add_column("property")
    table.add_column("value", justify="right")
    table.add_row("vertices / faces", f"{hand.num_vertices:,} / {len(hand.faces):,}")
    table.add_row("closed", "yes" if mesh.is_closed else "no")
    table.add_row("volume", f"{mesh.volume * 1e6:.0f} cm³")
    table.add_row("shape coefficients", str(hand.num_betas))
    for k, finger in enumerate(FINGERS):
        tip = rest.joints[0, 4 * k + 4] - rest.joints[0, 0]
        table.add_row(f"wrist → {finger} tip", f"{tip.norm().item() * 1e3:.0f} mm")
    out.print(table)
    if png is not None:
        from cams.viz import Camera, Shape, contact_sheet, render, write_png

        images = []
        for pose in (torch.zeros(1, 48, dtype=torch.float64), fist_pose(hand)):
            vertices = hand(pose).vertices[0].numpy()
            camera = Camera(direction=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0))
            images.append(render([Shape(vertices, hand.faces.numpy())], camera, (360, 360)))
        write_png(png, contact_sheet(images, columns=2))
        out.print(f"wrote {png}", markup=False, highlight=False)  # a path is not markup
