"""The `toonstudio` command. It drives the same pipeline as the GUI; it adds no logic of its own."""
from __future__ import annotations

import argparse
import sys
import traceback

from toonstudio import __version__


def _cmd_info(args) -> int:
    from toonstudio.io.project import load_project

    project = load_project(args.project)
    print(f"project {project.name!r}: {len(project.views)} views ({project.folder})")
    rows = [("#", "image", "angle_deg", "axis_x", "baseline_y", "scale")]
    for i, v in enumerate(project.views):
        rows.append((str(i), v.image, f"{v.angle_deg:g}", f"{v.axis_x:g}", f"{v.baseline_y:g}", f"{v.scale:g}"))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    for r in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="toonstudio",
        description="Turn-around drawings in, an editable NURBS character out.")
    parser.add_argument("--version", action="version", version=f"toonstudio {__version__}")
    parser.add_argument("--debug", action="store_true", help="show a full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    info = sub.add_parser("info", help="validate a project file and list its views")
    info.add_argument("project", help="path to project.json")
    info.set_defaults(run=_cmd_info)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 0
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print("toonstudio: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # every failure is one clear line; --debug shows the traceback
        if args.debug:
            traceback.print_exc()
        known = isinstance(exc, (ValueError, OSError, RuntimeError))
        prefix = "error" if known else f"internal error ({type(exc).__name__})"
        hint = "" if known or args.debug else " (run with --debug for details)"
        print(f"toonstudio: {prefix}: {exc}{hint}", file=sys.stderr)
        return 2
