"""STEP and IGES export through Open CASCADE: every part as one B-spline face, closed into a solid.

Open CASCADE comes from the optional extra (`pip install 'toonstudio[cad]'`, the cadquery-ocp
wheels: 150 MB installed, and 640 MB of VTK with them); without it the writers raise
CadUnavailable, which says so.

A part's surface becomes a Geom_BSplineSurface with the same degrees, knots and control points:
OCCT keeps a periodic direction's n unique poles and the knots of one period (U[p] .. U[n + p],
with multiplicities), as toonstudio does. The face on it gets OCCT's natural bounds: a seam
edge where u wraps and a degenerate edge at each pole, so a part with both pole caps is a closed
shell and is written as a solid; any other part is written as its face. Names and colours go
through XCAF (the part's name on its label, its colour on the surface), which both STEP AP214
and IGES carry.
"""
from __future__ import annotations

import signal

import numpy as np

from toonstudio.core.model import Model, part_colors
from toonstudio.io.scratch import bytes_written_by

INSTALL_HINT = "pip install 'toonstudio[cad]'"


class CadUnavailable(RuntimeError):
    """Open CASCADE (cadquery-ocp) is not installed."""

    def __init__(self, what: str):
        super().__init__(f"{what} export needs Open CASCADE, the optional extra: {INSTALL_HINT}")


def occt_available() -> bool:
    """Whether Open CASCADE loads. Its one extension module (OCP.OCP, about a second to initialise)
    is imported with SIGINT held back: pybind11 turns an interrupt during the initialisation into
    ImportError("initialization failed"), which would read as "not installed"; held, Ctrl-C
    arrives once the import is over, as KeyboardInterrupt."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        import OCP.Geom  # noqa: F401
    except ImportError:
        return False
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
    return True


def _knots_and_mults(knots: np.ndarray):
    from OCP.collections import Array1_double, Array1_int
    values, counts = np.unique(knots, return_counts=True)
    k, m = Array1_double(1, len(values)), Array1_int(1, len(values))
    for i, (value, count) in enumerate(zip(values.tolist(), counts.tolist()), start=1):
        k.SetValue(i, value)
        m.SetValue(i, count)
    return k, m


def occt_surface(surface):
    """The Geom_BSplineSurface of a toonstudio NurbsSurface, same parameters, same points."""
    from OCP.collections import Array2_double, Array2_gp_Pnt
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt

    pts, w = surface.control_points.tolist(), surface.weights.tolist()
    nu, nv = surface.shape
    poles, weights = Array2_gp_Pnt(1, nu, 1, nv), Array2_double(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            poles.SetValue(i + 1, j + 1, gp_Pnt(*pts[i][j]))
            weights.SetValue(i + 1, j + 1, w[i][j])
    knots = []
    for knot_vector, p, n, periodic in ((surface.knots_u, surface.degree_u, nu, surface.periodic_u),
                                        (surface.knots_v, surface.degree_v, nv, surface.periodic_v)):
        knots.append(_knots_and_mults(knot_vector[p:n + p + 1] if periodic else knot_vector))
    (ku, mu), (kv, mv) = knots
    return Geom_BSplineSurface(poles, weights, ku, kv, mu, mv, surface.degree_u, surface.degree_v,
                               surface.periodic_u, surface.periodic_v)


def part_shape(surface):
    """The part's face on its surface's natural bounds, or the solid it closes."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakeSolid
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepLib import BRepLib
    from OCP.TopoDS import TopoDS_Shell

    face = BRepBuilderAPI_MakeFace(occt_surface(surface), 1e-7).Face()
    if not (surface.periodic_u and len(surface.pole_rows()) == 2):
        return face
    shell = TopoDS_Shell()
    builder = BRep_Builder()
    builder.MakeShell(shell)
    builder.Add(shell, face)
    shell.Closed(True)
    solid = BRepBuilderAPI_MakeSolid(shell).Solid()
    BRepLib.OrientClosedSolid_s(solid)          # outward, whichever way the surface turns
    return solid if BRepCheck_Analyzer(solid).IsValid() else face


def _document(model: Model):
    """An XCAF document holding one labelled, coloured shape per part."""
    from OCP.Quantity import Quantity_Color, Quantity_TOC_RGB
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_ColorSurf, XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colours = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    part_colours = part_colors(model.parts)
    for part in model.parts:
        label = shapes.AddShape(part_shape(part.surface), False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(part.name))
        colours.SetColor(label, Quantity_Color(*part_colours[part.name], Quantity_TOC_RGB), XCAFDoc_ColorSurf)
    return doc


def _quiet_occt() -> None:
    """OCCT's transfer statistics go to stdout through its default messenger: keep only failures."""
    from OCP.Message import Message, Message_Gravity
    printers = Message.DefaultMessenger_s().Printers()
    for printer in printers:
        printer.SetTraceLevel(Message_Gravity.Message_Fail)


def model_step(model: Model) -> bytes:
    """The STEP (AP214) file of a model, world units as millimetres."""
    if not occt_available():
        raise CadUnavailable("STEP")
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs

    _quiet_occt()
    writer = STEPCAFControl_Writer()
    writer.SetNameMode(True)
    writer.SetColorMode(True)
    if not writer.Transfer(_document(model), STEPControl_AsIs):
        raise RuntimeError("Open CASCADE could not transfer the model to STEP")
    return bytes_written_by(lambda path: writer.Write(path) == IFSelect_RetDone, ".step")


def model_iges(model: Model) -> bytes:
    """The IGES 5.3 file of a model (faces as BRep entities, type 186), world units as millimetres."""
    if not occt_available():
        raise CadUnavailable("IGES")
    from OCP.IGESCAFControl import IGESCAFControl_Writer
    from OCP.Interface import Interface_Static

    _quiet_occt()
    Interface_Static.SetIVal_s("write.iges.brep.mode", 1)
    writer = IGESCAFControl_Writer()
    writer.SetNameMode(True)
    writer.SetColorMode(True)
    if not writer.Transfer(_document(model)):
        raise RuntimeError("Open CASCADE could not transfer the model to IGES")
    return bytes_written_by(lambda path: writer.Write(path), ".igs")
