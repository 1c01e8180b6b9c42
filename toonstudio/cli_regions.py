"""`toonstudio regions` (issue 12.4): the regions a project's line art closes inside each view's
outline, as part candidates matched across the views, and `--assign VIEW:REGION=PART` to make a
part drawing from them (io/region_parts.py; docs/project-format.md, "Parts from interior contours").
"""
from __future__ import annotations


def _cmd_regions(args) -> int:
    from toonstudio import pipeline
    from toonstudio.cli import _wrote
    from toonstudio.io.project import load_project, save_project
    from toonstudio.io.region_parts import (
        assign_across, assign_regions, parse_assignment, project_regions, unassigned_regions, write_part_drawing)
    from toonstudio.reconstruction.images import ImageError

    assignments = [parse_assignment(a) for a in args.assign or []]
    if args.across and not assignments:
        raise ValueError("--across: it goes with --assign (the regions to assign across the views)")
    project = load_project(args.project)
    try:
        pipeline.check_views(project)
        views, match = project_regions(project)
        wrote = []
        for view, regions, part in assignments:
            if regions is None:                 # the rest: of this view, or of every view
                if not 0 <= view < len(views):
                    raise ValueError(f"no view {view} (the project has views 0 to {len(views) - 1})")
                rest = {v: unassigned_regions(match, v) for v in (range(len(views)) if args.across else [view])}
                if not any(rest.values()):
                    where = "any view" if args.across else f"view {view}"
                    raise ValueError(f"--assign {view}:rest={part}: no region of {where} is left without a part")
                steps = []
                for v, ks in rest.items():
                    if ks:
                        steps.append(assign_regions(steps[-1].project if steps else project, v, ks, part, found=views[v]))
            elif args.across:
                steps = assign_across(project, views, match, view, regions, part)
            else:
                steps = [assign_regions(project, view, regions, part, found=views[view] if view < len(views) else None)]
            for done in steps:
                write_part_drawing(project, done.image, done.png)
                project = done.project
                if done.png is not None:
                    wrote.append(project.folder / done.image)
                print(f"part {part}: {done.image}" if done.png is not None else
                      f"part {part}: {done.image} dropped (the part is partly hidden in that view)")
            views, match = project_regions(project)   # the names the next --assign sees
        if assignments:
            save_project(project, args.project)
            views, match = project_regions(project)
    except (pipeline.ViewError, ImageError) as exc:
        raise type(exc)(f"{args.project}: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"{args.project}: {exc}") from None
    for path in dict.fromkeys(wrote if assignments else []):
        _wrote(args, path)
    if assignments:
        _wrote(args, args.project)
    out = []
    for i, (found, cands) in enumerate(zip(views, match.views)):
        v = project.views[i]
        counted = sum(c.counted for c in cands)
        print(f"view {i} ({v.angle_deg:g} deg, {v.image}): {counted} candidates of {len(cands)} regions")
        rows = []
        for r, c in zip(found.regions, cands):
            what = "candidate" if c.counted else "ornament"
            track = "-" if c.track is None else f"t{c.track}"
            rows.append((f"  {r.index}", what, r.kind.value, f"z {c.heights[0]:.2f}-{c.heights[1]:.2f}",
                         f"x {c.lateral:+.2f}", f"{r.area_px} px", track,
                         c.assigned and f"part {c.assigned}" or (c.name and f"offer {c.name}") or ""))
            out.append({"view": i, "region": r.index, "kind": r.kind.value, "candidate": c.counted,
                        "heights": [round(h, 4) for h in c.heights], "lateral": round(c.lateral, 4),
                        "area_px": r.area_px, "bbox": list(r.bbox), "track": c.track,
                        "assigned": c.assigned, "name": c.name})
        widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))] if rows else []
        for row in rows:
            print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    print("tracks (one part seen in several views): " + "; ".join(
        f"t{k}{' ' + match.track_names[k] if match.track_names[k] else ''}: "
        + ",".join(f"{v}:{r}" for v, r in t) for k, t in enumerate(match.tracks)))
    args.result.update(project=project.name, regions=out,
                       tracks=[{"members": [list(m) for m in t], "name": n}
                               for t, n in zip(match.tracks, match.track_names)])
    return 0


def add_commands(command) -> None:
    """The `regions` subcommand, on cli.build_parser's `command(name, help)`."""
    reg = command("regions", "list the regions the line art closes inside each view's outline, as part "
                             "candidates matched across the views; --assign makes part drawings of them")
    reg.add_argument("project", help="path to project.json")
    reg.add_argument("--assign", action="append", metavar="VIEW:REGION[,REGION...]=PART",
                     help="write the part's drawing in the view from these regions (added to the drawing it "
                          "has there) as views/v<VIEW>_<PART>.png, name it in the view's parts and save the "
                          "project (atomically); VIEW:rest=PART takes the view's regions no part has yet "
                          "(the rest of the figure); repeat for more, in order")
    reg.add_argument("--across", action="store_true",
                     help="each --assign also assigns the regions' matches in the other views (those not "
                          "much smaller than the largest: a part partly hidden in a view is left to the others)")
    reg.set_defaults(run=_cmd_regions)
