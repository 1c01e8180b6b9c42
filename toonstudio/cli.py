"""The `toonstudio` command. It drives the same pipeline as the GUI; it adds no logic of its own.

Exit status: 0 done; 1 the work failed (a project, a drawing or a model that cannot be used, a
file that cannot be written, an internal error); 2 a usage error (argparse's own, or a bad option
value: those errors name the option first, `--angles: ...`, in every command); 130 interrupted;
141 the reader of the output went away (`toonstudio info P | head -1`: quiet, as a program that
SIGPIPE ends). `--quiet` prints only errors; `--json` prints one JSON object on stdout instead of
the lines for people: {"command", "status", "files" written, and the command's own results, or
"error"}.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from contextlib import ExitStack, redirect_stderr, redirect_stdout

from toonstudio import __version__


def _cmd_info(args) -> int:
    """List the views, after reading everything `reconstruct` reads: each drawing and its
    silhouette, the settings and the strokes (the first problem is the error)."""
    from toonstudio import pipeline
    from toonstudio.refinement.strokes import refine_settings_of, strokes_of
    from toonstudio.io.project import load_project

    project = load_project(args.project)
    refine_settings_of(project)
    strokes = strokes_of(project)
    if "rig" in project.extra or "poses" in project.extra:
        from toonstudio.animation.rig import RigError, stored_rig_and_poses
        from toonstudio.core.errors import ProjectError
        try:
            stored_rig_and_poses(project.extra)
        except RigError as exc:
            raise ProjectError(args.project, exc.where, exc.reason) from None
    masks = []
    try:                                        # about the project as a whole: name its file
        pipeline.check_views(project)
        for i in range(len(project.views)):
            masks.append(pipeline.view_silhouette(project, i, project.settings.gap_px)[0])
    except pipeline.ViewError as exc:
        raise pipeline.ViewError(f"{args.project}: {exc}") from None
    print(f"project {project.name!r}: {len(project.views)} views, {len(strokes)} strokes ({project.folder})")
    rows = [("#", "image", "size", "silhouette px", "angle_deg", "axis_x", "baseline_y", "scale")]
    for i, (v, mask) in enumerate(zip(project.views, masks)):
        rows.append((str(i), v.image, f"{mask.shape[1]}x{mask.shape[0]}", str(int(mask.sum())), f"{v.angle_deg:g}",
                     f"{v.axis_x:g}", f"{v.baseline_y:g}", f"{v.scale:g}"))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    for r in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
    args.result.update(project=project.name, strokes=len(strokes), views=[
        {"image": v.image, "width": mask.shape[1], "height": mask.shape[0], "silhouette_px": int(mask.sum()),
         "angle_deg": v.angle_deg, "axis_x": v.axis_x, "baseline_y": v.baseline_y, "scale": v.scale}
        for v, mask in zip(project.views, masks)])
    return 0


def _cmd_calibrate(args) -> int:
    """Refine the views' frames so that the drawings agree; print old, new and the gain; --write saves."""
    from toonstudio import pipeline
    from toonstudio.io.project import load_project, save_project
    from toonstudio.reconstruction.calibration import PARAMETERS, CalibrationBounds

    only = tuple(PARAMETERS) if args.only == "all" else (args.only,)
    for option, value, most in (("--max-angle", args.max_angle, 90.0), ("--max-axis", args.max_axis, 1000.0),
                                ("--max-scale", args.max_scale, 0.9)):
        if not 0 <= value <= most:                  # NaN too
            raise ValueError(f"{option}: {value:g} is out of range (0 to {most:g})")
    bounds = CalibrationBounds(args.max_angle, args.max_axis, args.max_scale)
    project = load_project(args.project)
    try:
        calibrated, change = pipeline.calibrate_project(project, only, bounds, lambda f: _progress("calibrating", f),
                                                        propose=args.propose_angles)
    except pipeline.ViewError as exc:
        raise pipeline.ViewError(f"{args.project}: {exc}") from None
    rows = [("#", "image", "angle_deg", "axis_x", "baseline_y", "scale")]
    for r in change["views"]:
        rows.append((str(r["view"]), r["image"]) + tuple(
            f"{r['old'][k]:g}" if r["old"][k] == r["new"][k] else f"{r['old'][k]:g} -> {r['new'][k]:.6g}"
            for k in pipeline.CALIBRATED))
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    print(f"drawn pixels the other views carve away: {100 * change['unexplained_before']:.2f} % -> "
          f"{100 * change['unexplained_after']:.2f} %")
    if args.write:
        save_project(calibrated, args.project)
        print(f"wrote {args.project} (the old values are in its calibration_history)")
    args.result.update(change, written=bool(args.write))
    return 0


def _progress(stage: str, fraction: float, _last=[None]) -> None:
    if stage != _last[0]:  # one line per stage
        print(f"toonstudio: {stage}...", file=sys.stderr, flush=True)
        _last[0] = stage


def _wrote(args, path) -> None:
    """Tell of a written file: a line for people, an entry in --json's "files"."""
    print(f"wrote {path}")
    args.result.setdefault("files", []).append(str(path))


def _printable(text: str) -> str:
    """text with its control characters escaped (a name's newline or ESC must not drive the terminal)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _print_summary(args, result, paths) -> None:
    r = result.report
    args.result["report"] = r
    print(f"{_printable(r['project'])}: {r['parts']} parts, {r['control_points']} control points, "
          f"{r['total_s']:.2f} s")
    print("view  angle  IoU      image")
    for v in r["views"]:
        print(f"{v['view']:<4}  {v['angle_deg']:5g}  {v['iou']:.4f}   {_printable(v['image'])}")
    for s in r.get("strokes", []):
        res = "-" if s["residual_px"] is None else f"{s['residual_px']:.2f} px"
        print(f"stroke {s['id']} ({s['kind']}): {s['status']}, residual {res}")
    for line in r["notes"]:                     # the warnings are among the notes
        print(f"{'warning' if line in r['warnings'] else 'note'}: {line}")
    for path in paths.values():
        _wrote(args, path)


def _reconstruct(project_path: str, out_dir: str, correct: bool | None = None, budget: bool = True,
                 symmetry: str | None = None, more=None):
    """Reconstruct into out_dir, which is locked from before the run until its set is written.
    symmetry: --symmetry's text (auto, off or a front angle), over the project's setting.
    more(result) -> {name: bytes}: files written with the set (the demo's contact sheet)."""
    from dataclasses import replace

    from toonstudio import pipeline
    from toonstudio.core.atomic import OutputFolder
    from toonstudio.reconstruction.hull import HullError
    from toonstudio.refinement.strokes import refine_settings_of
    from toonstudio.io.project import load_project

    if not str(out_dir).strip():
        raise ValueError("--out: give the folder to write the model into")
    project = load_project(project_path)
    refine = refine_settings_of(project)            # settings.correct, unless --correct/--no-correct
    if correct is not None:
        refine = replace(refine, correct=correct)
    settings = project.settings
    if symmetry is not None:
        settings = replace(settings, symmetry=_symmetry_option(symmetry))
    with OutputFolder(out_dir) as out:              # refused at once if another run writes there
        try:
            result = pipeline.run(pipeline.RebuildRequest(project, settings, refine, budget=budget),
                                  _progress)
        except (pipeline.ViewError, pipeline.BudgetError, HullError) as exc:  # about the project as a whole: name its file
            raise type(exc)(f"{project_path}: {exc}") from None
        paths = pipeline.save_reconstruction(result, out, more(result) if more else {})
    return result, paths


def _symmetry_option(text: str):
    from toonstudio.reconstruction.build import symmetry_setting

    try:
        return symmetry_setting(text if text in ("auto", "off") else float(text))
    except ValueError:
        raise ValueError(f"--symmetry: expected auto, off or a front angle in degrees, got {text!r}") from None


def _cmd_reconstruct(args) -> int:
    result, paths = _reconstruct(args.project, args.out, args.correct, not args.no_budget, args.symmetry)
    _print_summary(args, result, paths)
    return 0


def _parse_angles(text: str) -> list[float]:
    try:
        angles = [float(a) for a in text.split(",")] if text.strip() else []
    except ValueError:                              # text, or an empty place: 0,,90
        raise ValueError(f"--angles: expected numbers separated by commas, got {text!r}") from None
    if not angles:
        raise ValueError("--angles: give at least one angle")
    for a in angles:
        if not -3600 <= a <= 3600:               # NaN too
            raise ValueError(f"--angles: {a:g} is out of range (-3600 to 3600 degrees)")
    return list(dict.fromkeys(angles))              # an angle given twice is rendered once


def _parse_size(text: str | None, least: tuple[int, int] = (8, 8)):
    """--size WIDTHxHEIGHT -> (w, h), each from `least` up to 8192; None stays None."""
    if text is None:
        return None
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size: expected WIDTHxHEIGHT, e.g. 512x512, got {text!r}") from None
    if not (least[0] <= w <= 8192 and least[1] <= h <= 8192):
        raise ValueError(f"--size: {w}x{h} is out of range ({least[0]}x{least[1]} to 8192x8192 pixels)")
    return w, h


def _cmd_render(args) -> int:
    from dataclasses import replace

    from toonstudio.core.atomic import make_folder, staged_files
    from toonstudio.io.model_json import load_model
    from toonstudio.render.images import write_png
    from toonstudio.render.model_views import ModelRenderer, angle_label, camera_for, contact_sheet, sheet_angles

    if args.angles is None and args.turntable is None and not args.contact_sheet:
        raise ValueError("--angles: give the angles to render (or --turntable N, or --contact-sheet)")
    if args.turntable is not None:
        from toonstudio.render.turntable import turntable_angles
        turntable_angles(args.turntable)            # its range, before the model is read
    angles = _parse_angles(args.angles) if args.angles is not None else []
    size = _parse_size(args.size)
    if args.line_width is not None and not 0.25 <= args.line_width <= 64:
        raise ValueError(f"--line-width: {args.line_width:g} is out of range (0.25 to 64 pixels)")
    if args.svg and args.mode != "lines":
        raise ValueError("--svg: SVG contours come with --mode lines")
    if args.transparent and args.mode == "mask":
        raise ValueError("--transparent: a mask has no background to leave out")
    if not -90 <= args.elevation <= 90:
        raise ValueError(f"--elevation: {args.elevation:g} is out of range (-90 to 90 degrees)")
    model = load_model(args.model)
    if args.angles is None and args.contact_sheet:
        angles = sheet_angles(model)
    cameras = [camera_for(model, a, args.frame_of_view, size, args.elevation) for a in angles]
    if args.turntable is not None:              # before anything is written
        from toonstudio.render.turntable import check_turntable
        shape = camera_for(model, 0.0, args.frame_of_view, size, args.elevation)
        check_turntable(args.turntable, shape.width, shape.height, args.turntable_video, not args.no_budget)
    named = {}
    for a in angles:                         # one file per angle: names keep one decimal
        other = named.setdefault(angle_label(a), a)
        if other != a:
            raise ValueError(f"--angles: {other:g} and {a:g} would both be written as "
                             f"{args.mode}_{angle_label(a)}.png (file names keep one decimal of the angle)")
    renderer = ModelRenderer()
    if args.line_width is not None:
        renderer.line_style = replace(renderer.line_style, line_width=float(args.line_width))
    out = make_folder(args.out)
    suffix = f"_e{angle_label(args.elevation)}" if args.elevation else ""
    tiles, written = [], []
    inputs = {round(v.frame.angle_deg % 360, 3) for v in model.views}
    with staged_files(out, f"{args.mode}_render") as stage:         # every angle's image, or none
        for a, camera in zip(angles, cameras):
            stem = f"{args.mode}_{angle_label(a)}{suffix}"
            if args.mode == "lines":
                drawing = renderer.render_lines(model, camera, transparent=args.transparent)
                image = drawing.image
                if args.svg:
                    from toonstudio.render.svg import write_svg
                    write_svg(stage / f"{stem}.svg", drawing, [p.name for p in model.parts],
                              title=f"{model.name} at {angle_label(a)} deg")
                    written.append(f"{stem}.svg")
            else:
                image = renderer.render(model, camera, args.mode, args.transparent)
            write_png(stage / f"{stem}.png", image)
            written.append(f"{stem}.png")
            tiles.append((f"{angle_label(a)} deg", image, round(float(a) % 360, 3) in inputs))
        if args.contact_sheet and tiles:
            sheet = f"{args.mode}_contact_sheet{suffix}.png"
            write_png(stage / sheet, contact_sheet(tiles, columns=min(4, len(tiles))))
            written.append(sheet)
    for name in written:
        _wrote(args, out / name)
    if args.turntable is not None:
        from toonstudio.render.turntable import render_turntable

        result = render_turntable(renderer, model, args.turntable, out, args.mode, args.frame_of_view, size,
                                  args.elevation, angles[0] if angles else 0.0, args.transparent,
                                  args.turntable_video, budget=not args.no_budget)
        print(f"wrote {len(result['frames'])} frames {result['frames'][0]} ... {result['frames'][-1]}")
        args.result.setdefault("files", []).extend(map(str, result["frames"]))
        if result["video"] is not None:
            _wrote(args, result["video"])
    return 0


def _cmd_demo(args) -> int:
    from toonstudio.render.images import png_bytes
    from toonstudio.render.model_views import ModelRenderer, angle_label, camera_for, contact_sheet
    from toonstudio.resources import sample_project

    def sheet(result) -> dict[str, bytes]:          # written with the model's set, or not at all
        model = result.model
        inputs = {round(v.frame.angle_deg % 360, 3) for v in model.views}
        renderer = ModelRenderer()
        tiles = [(f"{angle_label(a)} deg", renderer.render(model, camera_for(model, a), "shaded"),
                  round(float(a), 3) in inputs) for a in range(0, 360, 45)]
        return {"contact_sheet.png": png_bytes(contact_sheet(tiles))}

    result, paths = _reconstruct(str(sample_project()), args.out, more=sheet)
    _print_summary(args, result, paths)
    print(f"Open {paths['model.glb']} in any 3D viewer, or look at {paths['contact_sheet.png']}.")
    return 0


def _parse_segments(text: str | None):
    """--segments U,V -> (U, V) whole numbers; None stays None (the range: io.export)."""
    if text is None:
        return None
    try:
        u, v = (int(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--segments: expected two whole numbers AROUND,ALONG, e.g. 96,48, got {text!r}") from None
    return u, v


def _cmd_export(args) -> int:
    from toonstudio.io.export import ExportOptions, export_model, format_of
    from toonstudio.io.model_json import load_model

    fmt = args.format or format_of(args.out)
    if fmt is None:
        raise ValueError(f"--format: give it, or an --out file name ending in a known suffix, not {args.out!r}")
    options = ExportOptions(args.tolerance, _parse_segments(args.segments), args.up, args.split, args.force)
    options.check_for(fmt)                      # before the model is read
    files = export_model(load_model(args.model), fmt, args.out, options)
    args.result["format"] = fmt
    for path in files:
        _wrote(args, path)
    return 0


def _cmd_gui(args) -> int:
    from toonstudio.ui.app import run  # Qt is imported only here: the other commands never load it

    return run(args.project, args.screenshot, args.angle, args.mode, _parse_size(args.size, (200, 150)),
               zoom=args.zoom)


class _Parser(argparse.ArgumentParser):
    """argparse's parser, whose usage errors also print --json's object: a run given --json has
    one JSON object on stdout, whatever happens (`json_requested`, set by main)."""

    json_requested = False

    def error(self, message):
        if self.json_requested:
            command = self.prog.split(" ", 1)[1] if " " in self.prog else None
            print(json.dumps({"command": command, "status": 2, "error": message}))
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    from toonstudio.io.export import FORMATS    # loads no numpy: --help and --version stay quick

    parser = _Parser(
        prog="toonstudio",
        description="Turn-around drawings in, an editable NURBS character out.")
    parser.add_argument("--version", action="version", version=f"toonstudio {__version__}")
    flags = {"--debug": "show a full traceback on errors", "--quiet": "print nothing but errors",
             "--json": "print one JSON object on stdout (the files written, the results) instead of lines"}
    for flag, text in flags.items():
        parser.add_argument(flag, action="store_true", help=text)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.commands = sub.choices                   # {name: its parser}, filled in below
    # the flags after the command too (SUPPRESS: a command's default must not undo the global flag)
    common = argparse.ArgumentParser(add_help=False)
    for flag, text in flags.items():
        common.add_argument(flag, action="store_true", default=argparse.SUPPRESS, help=text)

    def command(name: str, help: str) -> argparse.ArgumentParser:      # noqa: A002 - argparse's name
        return sub.add_parser(name, help=help, parents=[common])

    info = command("info", "validate a project: read its settings, strokes and every drawing "
                                       "(its silhouette), and list its views")
    info.add_argument("project", help="path to project.json")
    info.set_defaults(run=_cmd_info)

    rec = command("reconstruct", "build the NURBS model from a project's drawings")
    rec.add_argument("project", help="path to project.json")
    rec.add_argument("--out", required=True, help="output folder for model.json, model.glb, model.obj, report.json")
    rec.add_argument("--correct", action=argparse.BooleanOptionalAction, default=None,
                     help="model correction: pull the model's outline onto every drawing's silhouette "
                          "(default: the project's settings.correct, else off)")
    rec.add_argument("--symmetry", metavar="auto|A|off",
                     help="mirror symmetry about the vertical plane facing the view at angle A, found from "
                          "the drawings (auto), or off (default: the project's settings.symmetry, else off)")
    rec.add_argument("--no-budget", action="store_true",
                     help="go ahead when the estimated work is over the budget (60 s, 2 GB; docs/reliability.md)")
    rec.set_defaults(run=_cmd_reconstruct)

    cal = command("calibrate", "refine every view's angle, axis, baseline and scale (view 0 kept) so that the "
                               "drawings agree best")
    cal.add_argument("project", help="path to project.json")
    cal.add_argument("--only", choices=["angles", "axes", "scales", "all"], default="all",
                     help="what to refine (axes: axis_x and baseline_y; default all)")
    cal.add_argument("--propose-angles", action="store_true",
                     help="for drawings that came without angles: propose the angles they agree on, in their "
                          "order (round the turn, over half of it or every 45 degrees), not reading the given ones")
    cal.add_argument("--write", action="store_true",
                     help="save the calibrated project (atomically; the old values go into calibration_history)")
    cal.add_argument("--max-angle", type=float, default=15.0, help="how far an angle may move, degrees (15)")
    cal.add_argument("--max-axis", type=float, default=40.0, help="how far an axis or baseline may move, px (40)")
    cal.add_argument("--max-scale", type=float, default=0.1, help="how far a scale may move, a share (0.1)")
    cal.set_defaults(run=_cmd_calibrate)

    ren = command("render", "render a model at any angles in a view's pixel frame")
    ren.add_argument("model", help="path to model.json")
    ren.add_argument("--angles", help="comma-separated angles in degrees, e.g. 0,22.5,90 (a negative first "
                                      "one: --angles=-45,0); file names keep one decimal: mask_22.5.png")
    ren.add_argument("--mode", default="shaded", choices=["mask", "shaded", "toon", "lines"],
                     help="mask, shaded, toon (flat tones and outlines) or lines (a line drawing)")
    ren.add_argument("--out", required=True, help="output folder; writes <mode>_<angle>.png")
    ren.add_argument("--frame-of-view", type=int, default=0, help="render in this input view's frame (default 0)")
    ren.add_argument("--size", help="image size WIDTHxHEIGHT (default: the view's image size)")
    ren.add_argument("--elevation", type=float, default=0.0,
                     help="degrees above (positive) or below the turn-around's horizontal view (default 0)")
    ren.add_argument("--transparent", action="store_true", help="transparent background (not for masks)")
    ren.add_argument("--line-width", type=float, help="lines mode: stroke width in pixels (default 2)")
    ren.add_argument("--svg", action="store_true",
                     help="lines mode: also write the visible contours as <mode>_<angle>.svg in the view's pixel frame")
    ren.add_argument("--contact-sheet", action="store_true",
                     help="also write <mode>_contact_sheet.png: the angles in a labelled grid, input angles marked "
                          "(without --angles: every 45 degrees plus the model's input angles)")
    ren.add_argument("--turntable", type=int, metavar="N",
                     help="also render N frames over 360 degrees (from the first angle, or 0): "
                          "<mode>_turntable_NNN.png and an animation")
    ren.add_argument("--turntable-video", default="gif", choices=["gif", "mp4", "none"],
                     help="animation format for --turntable (default gif; mp4 is H.264 through imageio-ffmpeg)")
    ren.add_argument("--no-budget", action="store_true",
                     help="go ahead with a turntable estimated to take over 10 min (docs/reliability.md)")
    ren.set_defaults(run=_cmd_render)

    exp = command("export", "write a model.json as NURBS (3dm, STEP, IGES) or meshes (glb, obj, stl)")
    exp.add_argument("model", help="path to model.json")
    exp.add_argument("--format", choices=list(FORMATS),
                     help="3dm (Rhino), step and iges (CAD; pip install 'toonstudio[cad]'), glb, obj (with an "
                          ".mtl), stl, json (default: from the --out suffix)")
    exp.add_argument("--out", required=True, help="the file to write")
    exp.add_argument("--force", action="store_true", help="replace the file if it exists")
    density = exp.add_mutually_exclusive_group()
    density.add_argument("--tolerance", type=float, metavar="T",
                         help="meshes: chords at most T world units off the surface (default: a quarter "
                              "of a pixel of view 0)")
    density.add_argument("--segments", metavar="U,V", help="meshes: U segments around and V along every part")
    exp.add_argument("--up", choices=["y", "z"],
                     help="obj and stl: the up axis (default: y for obj, as Blender and Maya expect; z for stl)")
    exp.add_argument("--split", action="store_true", help="stl: one file per part, FILE-<part>.stl")
    exp.set_defaults(run=_cmd_export)

    from toonstudio.cli_animation import add_commands as add_animation_commands
    add_animation_commands(command)             # pose, inbetween (issue 16)
    from toonstudio.cli_regions import add_commands as add_region_commands
    add_region_commands(command)                # regions (issue 12.4)

    demo = command("demo", "reconstruct the bundled sample and write a contact sheet")
    demo.add_argument("--out", default="toonstudio-demo", help="output folder (default ./toonstudio-demo)")
    demo.set_defaults(run=_cmd_demo)

    gui = command("gui", "open the desktop app (the default when no command is given)")
    gui.add_argument("project", nargs="?", help="a project.json to open")
    gui.add_argument("--screenshot", metavar="PNG", help="QA: open offscreen, wait for the model, save a "
                                                         "screenshot of the window and exit")
    gui.add_argument("--angle", type=float, help="show the reprojected view at this angle (degrees)")
    gui.add_argument("--mode", help="render mode of the reprojected view: lines, toon, shaded or mask")
    gui.add_argument("--size", help="window size WIDTHxHEIGHT (default: the saved size)")
    gui.add_argument("--zoom", type=float, help="with --screenshot: zoom the canvas in this many times about its centre")
    gui.set_defaults(run=_cmd_gui)
    return parser


def _opening_a_project(parser, argv: list[str]) -> list[str]:
    """`toonstudio PROJECT.json` is `toonstudio gui PROJECT.json` (a file manager's Open With)."""
    first = next((k for k, a in enumerate(argv) if not a.startswith("-")), None)
    if first is not None and argv[first] not in parser.commands and argv[first].lower().endswith(".json"):
        return [*argv[:first], "gui", *argv[first:]]
    return argv


def main(argv: list[str] | None = None) -> int:
    for stream in (sys.stdout, sys.stderr):     # a path the terminal cannot show must not fail the run
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    parser = build_parser()
    argv = _opening_a_project(parser, sys.argv[1:] if argv is None else list(argv))
    _Parser.json_requested = "--json" in argv
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):  # plain `toonstudio` opens the desktop app
        args = parser.parse_args([*(["--debug"] if args.debug else []), "gui"])
    args.result = {}
    try:
        with ExitStack() as stack:              # the lines for people go, errors stay
            devnull = stack.enter_context(open(os.devnull, "w"))
            if args.quiet or args.json:
                stack.enter_context(redirect_stdout(devnull))
            if args.quiet:
                stack.enter_context(redirect_stderr(devnull))
            status = args.run(args)
        if args.json:
            print(json.dumps({"command": args.command, "status": status, **args.result}))
        return status
    except BrokenPipeError:                     # Python's signal documentation, "Note on SIGPIPE"
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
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
        status = 2 if isinstance(exc, ValueError) and str(exc).startswith("--") else 1
        if args.json:
            print(json.dumps({"command": args.command, "status": status, "error": str(exc)}))
        return status
