"""The ``gallery`` command: the paper's Fig. 6, YCB objects grasped at full motor torque
(:mod:`.gallery`). Registered on :data:`.cli.main` when :mod:`.cli` is imported."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import click

from .cli import _out_dir, main


@main.command()
@click.option("--objects", "names", default=None, metavar="NAMES",
              help="Comma-separated YCB names or numbers (007,055,...); default the whole gallery (--list).")
@click.option("--steps", type=click.IntRange(1, 10000), default=40, show_default=True,
              help="Torque steps of each closing.")
@click.option("--jobs", type=click.IntRange(1, 64), default=1, show_default=True,
              help="Objects grasped at once, each in a process of its own.")
@click.option("--no-pulls", is_flag=True, help="Only whether each object is held (no payload or horizontal pull).")
@click.option("--list", "list_only", is_flag=True, help="List the gallery's objects, their gripper and placement.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Write gallery.json, gallery.png/.svg, report.md and report.html here.")
def gallery(names: Optional[str], steps: int, jobs: int, no_pulls: bool, list_only: bool, as_json: bool,
            out: Optional[Path]) -> None:
    """Grasp YCB objects with the power and the pinch gripper at full motor torque (Fig. 6)."""
    from .gallery import gallery_markdown, gallery_objects, plot_gallery, run_gallery

    chosen = gallery_objects([n.strip() for n in names.split(",") if n.strip()] if names else None)
    if list_only:
        for o in chosen:
            click.echo(f"{o.ycb} ({o.hand.value}, {1e3 * o.mass:.4g} g{', decomposed' if o.decompose else ''}): "
                       f"{o.placement}")
        return
    data = run_gallery(chosen, steps=steps, pulls=not no_pulls, jobs=jobs,
                       echo=(lambda s: None) if as_json else click.echo)
    if out is not None:
        from .report import write_report

        folder = _out_dir(out)
        (folder / "gallery.json").write_text(json.dumps(data, indent=1))
        figures = plot_gallery(data, folder / "gallery.png")
        reports = write_report(folder, gallery_markdown(data))
        written = ["gallery.json", *(p.name for p in figures), *(p.name for p in reports)]
    if as_json:
        click.echo(json.dumps(data))
    else:
        click.echo(f"{data['held']} of {len(data['objects'])} held at {data['torque']:g} N*m "
                   f"({data['tension']:g} N a tendon), {data['seconds']:.1f} s")
        if out is not None:
            click.echo(f"wrote {', '.join(str(folder / w) for w in written)}")
