"""The animation commands of `toonstudio` (issue 16): `pose` registers keyframe drawings, `inbetween`
draws the frames between key poses. The rig and the key poses live in the project file (`rig`,
`poses`: docs/project-format.md); the work is toonstudio.animation's.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

VIDEOS = ("gif", "mp4", "none")


def _wrote(args, path) -> None:
    from toonstudio.cli import _wrote as wrote
    wrote(args, path)


def _model_of(args, project):
    """--model's model, or the project reconstructed (in memory) when it is not given."""
    from toonstudio.io.model_json import load_model

    if args.model:
        return load_model(args.model)
    from toonstudio import pipeline
    from toonstudio.cli import _progress

    try:
        return pipeline.run(pipeline.RebuildRequest(project, project.settings), _progress).model
    except ValueError as exc:
        raise type(exc)(f"{args.project}: {exc}") from None


def _rig_and_poses(path, project, model, build: bool = False):
    """The project's rig (checked against the model; built from the model when the project has
    none and `build`) and key poses; ProjectError names the field."""
    from toonstudio.animation.rig import RigError, rig_and_poses
    from toonstudio.core.errors import ProjectError

    try:
        return rig_and_poses(project.extra, model, build)
    except RigError as exc:
        raise ProjectError(path, exc.where, exc.reason) from None


def _cmd_pose(args) -> int:
    from toonstudio.animation.register import RegistrationSettings, load_keyframe, register
    from toonstudio.animation.rig import keyframe_entry, with_pose
    from toonstudio.core.atomic import make_folder
    from toonstudio.io.model_json import save_model
    from toonstudio.io.project import PART_NAME, load_project, save_project

    if not PART_NAME.fullmatch(args.name) or args.name == "rest":
        raise ValueError(f"--name: letters, digits, _ and - (up to 64), not 'rest', got {args.name!r}")
    angles = args.angle or []
    if len(angles) != len(args.keyframe):
        raise ValueError(f"--angle: give one for each --keyframe ({len(args.keyframe)} keyframes, {len(angles)} angles)")
    for a in angles:
        if not -360 <= a <= 360:
            raise ValueError(f"--angle: {a:g} is out of range (-360 to 360 degrees)")
    for k in args.keyframe:
        if not Path(k).is_file():
            raise FileNotFoundError(f"--keyframe: no such drawing: {k}")
    if args.blend not in ("dq", "linear"):
        raise ValueError(f"--blend: dq or linear, not {args.blend!r}")
    project = load_project(args.project)
    model = _model_of(args, project)
    rig, poses = _rig_and_poses(args.project, project, model, build=True)
    if args.init is not None and args.init not in poses:
        raise ValueError(f"--init: the project has no pose {args.init!r} (it has {', '.join(sorted(poses))})")
    if not 0 <= args.frame_of_view < len(model.views):
        raise ValueError(f"--frame-of-view: the model has views 0 to {len(model.views) - 1}, not {args.frame_of_view}")
    view = model.views[args.frame_of_view]
    names = [p.name for p in model.parts]
    keys = [load_keyframe(path, view, a, project.settings.gap_px, names) for path, a in zip(args.keyframe, angles)]
    start = time.perf_counter()
    result = register(model, rig, keys, poses[args.init or "rest"], RegistrationSettings(blend=args.blend),
                      progress=lambda f: None)
    from toonstudio.animation.rig import pose_model

    keyframes = [keyframe_entry(p, project.folder, a, i) for p, a, i in zip(args.keyframe, angles, result.ious)]
    pose = replace(result.pose, extra={"keyframes": keyframes})
    posed = pose_model(model, rig, pose, args.blend)
    posed = replace(posed, provenance={**dict(model.provenance), "pose": args.name})
    make_folder(args.out)
    save_model(posed, Path(args.out) / "model.json")
    save_project(replace(project, extra=with_pose(project.extra, rig, args.name, pose)), args.project)
    seconds = time.perf_counter() - start
    print(f"pose {args.name!r}: residual {result.residual:.4f} (1 - IoU), {result.evaluations} masks, {seconds:.1f} s")
    for k in keyframes:
        print(f"  keyframe {k['image']} at {k['angle_deg']:g} deg: IoU {k['iou']:.4f}")
    for part, angles_deg in pose.rotations_deg.items():
        print(f"  {part}: {', '.join(f'{a:.1f}' for a in angles_deg)} deg about x, y, z")
    print(f"stored pose {args.name!r} and the rig in {args.project}")
    _wrote(args, Path(args.out) / "model.json")
    args.result.update(pose=args.name, residual=result.residual, ious=[float(i) for i in result.ious],
                       rotations_deg={k: list(v) for k, v in pose.rotations_deg.items()},
                       translation=list(pose.translation), seconds=seconds, evaluations=result.evaluations)
    return 0


def _cmd_inbetween(args) -> int:
    import numpy as np

    from toonstudio.animation.frames import animate, check_frame_options, render_frames
    from toonstudio.animation.inbetween import EASES
    from toonstudio.io.project import load_project
    from toonstudio.render.model_views import ModelRenderer

    if args.ease not in EASES:
        raise ValueError(f"--ease: choose one of {', '.join(EASES)}, not {args.ease!r}")
    if not 1 <= args.fps <= 240:
        raise ValueError(f"--fps: {args.fps:g} is out of range (1 to 240)")
    if args.seconds is not None and not 0 < args.seconds <= 3600 / args.fps:        # NaN too
        raise ValueError(f"--seconds: {args.seconds:g} is out of range (up to 3600 frames at --fps {args.fps:g})")
    frames = args.frames if args.frames is not None else int(round(args.seconds * args.fps)) + 1
    if not 2 <= frames <= 3600:
        raise ValueError(f"--frames: from 2 to 3600 frames, got {frames}")
    if not -3600 <= args.angle <= 3600:
        raise ValueError(f"--angle: {args.angle:g} is out of range (-3600 to 3600 degrees)")
    check_frame_options(args.mode, args.svg)        # before the model is made
    if args.gltf:                                   # before the frames are drawn
        _check_new_file(args.gltf, args.force, "--gltf", made=args.out)
    project = load_project(args.project)
    model = _model_of(args, project)
    rig, poses = _rig_and_poses(args.project, project, model)
    names = [args.start, *(args.via or []), args.end]
    for option, name in zip(["--from", *["--via"] * len(args.via or []), "--to"], names):
        if name not in poses:
            raise ValueError(f"{option}: the project has no pose {name!r} (it has {', '.join(sorted(poses))})")
    keys = [poses[n] for n in names]
    size = None
    if args.size:
        from toonstudio.cli import _parse_size
        size = _parse_size(args.size)
    start = time.perf_counter()
    animation = animate(model, rig, keys, frames, args.ease)
    renderer = ModelRenderer(mesh_cache=None)        # every frame's surfaces are new: cache none
    result = render_frames(renderer, animation, args.out, args.mode, args.angle, args.frame_of_view, size,
                           args.svg, args.video, args.fps, key_names=(names[0], names[-1]))
    seconds = time.perf_counter() - start
    # continuity: each part's step between frames (its control points' mean move) against its mean step
    centres = np.array([[p.surface.control_points.reshape(-1, 3).mean(0) for p in m.parts] for m in animation.models])
    steps = np.linalg.norm(np.diff(centres, axis=0), axis=2)                     # (frames - 1, parts)
    mean = steps.mean(axis=0)
    ratio = float(np.max(np.where(mean > 1e-9, steps.max(axis=0) / np.maximum(mean, 1e-12), 0.0)))
    print(f"{frames} frames {' -> '.join(names)} ({args.ease}), {args.mode}, {seconds:.1f} s; "
          f"the largest step of a part is {ratio:.2f} times its mean step")
    for path in result["frames"][:1] + result["frames"][-1:]:
        _wrote(args, path)
    args.result.setdefault("files", []).extend(str(p) for p in result["frames"][1:-1])
    for path in result["svgs"]:
        args.result["files"].append(str(path))
    for path in (result["video"], result["sheet"]):
        if path is not None:
            _wrote(args, path)
    if args.gltf:
        from toonstudio.animation.gltf import animation_glb
        from toonstudio.core.atomic import write_bytes_atomic

        write_bytes_atomic(args.gltf, animation_glb(model, rig, keys, animation.times, args.fps,
                                                    name="-".join(names)))
        _wrote(args, args.gltf)
    args.result.update(frames=frames, keys=names, seconds=seconds, largest_step_ratio=ratio)
    return 0


def _check_new_file(path: str, force: bool, option: str, made: str) -> None:
    """Raise for an output file that cannot be written, or exists without `force`; its folder
    may be `made`, the one the run makes."""
    from toonstudio.core.atomic import check_replaceable

    target = Path(path)
    if not target.parent.is_dir() and target.parent.resolve() != Path(made).resolve():
        raise FileNotFoundError(f"{option}: cannot write {target.name}: the folder {target.parent} does not exist")
    check_replaceable(target)
    if target.exists() and not force:
        raise FileExistsError(f"{option}: {target} already exists (--force replaces it)")


def add_commands(command) -> None:
    """The `pose` and `inbetween` subcommands, on cli.build_parser's `command(name, help)`."""
    pose = command("pose", "register keyframe drawings: find the pose of the model that matches them, and "
                           "store it in the project")
    pose.add_argument("project", help="path to project.json (gets the rig and the pose)")
    pose.add_argument("--keyframe", action="append", required=True, metavar="DRAWING",
                      help="a drawing of the pose, in a view's frame (repeat for several angles)")
    pose.add_argument("--angle", action="append", type=float, metavar="A",
                      help="the keyframe's view angle in degrees (one for each --keyframe)")
    pose.add_argument("--name", required=True, help="the pose's name in the project")
    pose.add_argument("--init", help="start from this stored pose (default rest)")
    pose.add_argument("--model", help="the rest model (DIR/model.json; default: reconstruct the project)")
    pose.add_argument("--frame-of-view", type=int, default=0,
                      help="the keyframes are drawn in this input view's pixel frame (default 0)")
    pose.add_argument("--blend", default="dq", help="joint blend: dq (dual quaternion, default) or linear")
    pose.add_argument("--out", required=True, help="output folder for the posed model.json")
    pose.set_defaults(run=_cmd_pose)

    ib = command("inbetween", "draw the in-between frames from one key pose to another")
    ib.add_argument("project", help="path to project.json (with its rig and poses)")
    ib.add_argument("--from", dest="start", required=True, help="the first key pose (rest, or a stored pose)")
    ib.add_argument("--to", dest="end", required=True, help="the last key pose")
    ib.add_argument("--via", action="append", help="a key pose on the way (repeat; a spline goes through all)")
    count = ib.add_mutually_exclusive_group(required=True)
    count.add_argument("--frames", type=int, help="the number of frames, both keys included")
    count.add_argument("--seconds", type=float, help="the length in seconds (frames = seconds x fps + 1)")
    ib.add_argument("--fps", type=float, default=25.0, help="frames a second (default 25)")
    ib.add_argument("--ease", default="in-out", help="linear, in, out or in-out (default)")
    ib.add_argument("--mode", default="lines", choices=["lines", "toon", "shaded"], help="how to draw (default lines)")
    ib.add_argument("--angle", type=float, default=0.0, help="the view angle in degrees (default 0)")
    ib.add_argument("--frame-of-view", type=int, default=0, help="draw in this input view's frame (default 0)")
    ib.add_argument("--size", help="image size WIDTHxHEIGHT (default: the view's image size)")
    ib.add_argument("--svg", action="store_true", help="lines mode: also an SVG a frame")
    ib.add_argument("--video", default="gif", choices=list(VIDEOS), help="the preview: gif (default), mp4 or none")
    ib.add_argument("--gltf", metavar="FILE", help="also write the animation as a skinned glTF (.glb)")
    ib.add_argument("--force", action="store_true", help="replace the --gltf file if it exists")
    ib.add_argument("--model", help="the rest model (DIR/model.json; default: reconstruct the project)")
    ib.add_argument("--out", required=True, help="output folder for the frames")
    ib.set_defaults(run=_cmd_inbetween)
