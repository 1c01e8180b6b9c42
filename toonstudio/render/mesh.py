"""The render package draws `toonstudio.core.mesh.Mesh` triangle meshes."""
from toonstudio.core.mesh import Mesh, bounding_sphere

__all__ = ["Mesh", "bounding_sphere"]
