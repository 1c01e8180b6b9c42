"""Rhino .3dm export through rhino3dm (McNeel's OpenNURBS): every part as its true NURBS surface.

One named surface object per part, on one layer named after the model, in the part's colour.
toonstudio's knot vectors carry the two end knots that OpenNURBS leaves out ("superfluous
knots": an OpenNURBS knot vector has order + cv_count - 2 entries), so each is written without
them. A periodic direction stores its n unique control points and wraps the first p; OpenNURBS
stores all n + p, so the wrapped ones are written out again, and the surface stays periodic
(`IsPeriodic`): Rhino keeps its seam smooth when it is edited.
"""
from __future__ import annotations

import numpy as np
import rhino3dm

from toonstudio.core.model import Model, part_colors
from toonstudio.io.scratch import bytes_written_by

#: the 3dm archive version written: Rhino 7 and later open it
ARCHIVE_VERSION = 7


def on_surface(surface) -> rhino3dm.NurbsSurface:
    """The OpenNURBS form of a toonstudio NurbsSurface, same parameters, same points."""
    pts, w = surface.control_points, surface.weights
    degrees, periodic = (surface.degree_u, surface.degree_v), (surface.periodic_u, surface.periodic_v)
    for axis, (p, per) in enumerate(zip(degrees, periodic)):
        if per:                                     # wrap: P_0 .. P_{n-1}, P_0 .. P_{p-1}
            pts = np.concatenate([pts, np.take(pts, range(p), axis)], axis)
            w = np.concatenate([w, np.take(w, range(p), axis)], axis)
    nu, nv = w.shape
    out = rhino3dm.NurbsSurface.Create(3, surface.rational, degrees[0] + 1, degrees[1] + 1, nu, nv)
    for target, knots in ((out.KnotsU, surface.knots_u), (out.KnotsV, surface.knots_v)):
        for i, k in enumerate(knots[1:-1].tolist()):
            target[i] = k
    cvs = np.concatenate([pts * w[..., None], w[..., None]], axis=2).tolist()   # homogeneous
    for i in range(nu):
        for j in range(nv):
            out.Points[i, j] = rhino3dm.Point4d(*cvs[i][j])
    if not out.IsValid:
        raise ValueError("the surface is not a valid OpenNURBS surface")
    return out


def model_3dm(model: Model) -> bytes:
    """The .3dm file of a model: one surface object per part, named and coloured, on a layer."""
    doc = rhino3dm.File3dm()
    doc.ApplicationName = "toonstudio"
    layer = rhino3dm.Layer()
    layer.Name = model.name or "toonstudio"
    layer_index = doc.Layers.Add(layer)
    colours = part_colors(model.parts)
    for part in model.parts:
        attributes = rhino3dm.ObjectAttributes()
        attributes.Name = part.name
        attributes.LayerIndex = layer_index
        attributes.ObjectColor = tuple(round(255 * c) for c in colours[part.name]) + (255,)
        attributes.ColorSource = rhino3dm.ObjectColorSource.ColorFromObject
        doc.Objects.AddSurface(on_surface(part.surface), attributes)
    return bytes_written_by(lambda path: doc.Write(path, ARCHIVE_VERSION), ".3dm")
