"""Geometry: planform partitions and surfaces, aerodynamic panel meshes, elastic axis."""

from jaxwing.geometry.elastic_axis import ElasticAxis, MeshBeamMap, element_frames, elastic_axis, mesh_beam_map
from jaxwing.geometry.mesh import SurfaceMesh, mirrored_surface_mesh, strip_points, surface_mesh
from jaxwing.geometry.planform import (
    ControlSurface,
    LiftingSurface,
    Partition,
    Planform,
    attach_to_tip,
    lifting_surface,
    lifting_surfaces,
    planform,
    sections,
    tip_leading_edge,
    tip_trailing_edge,
)
