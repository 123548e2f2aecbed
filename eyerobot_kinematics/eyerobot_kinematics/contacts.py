"""Where the needle touches the scene: the eye wall, the retina, the trocar.

Pure geometry on the needle's pose and the scene, shared by the simulator (which
reports contacts) and the planner and controller (which check a motion before
making it). The needle is a straight shaft of the model's diameter and length
that ends at the tip (DH frame 6) and runs back along -z of the tip frame.
"""

from dataclasses import dataclass

import numpy as np

from .kinematics import forward
from .model import RobotModel, default_model
from .scene import Scene

EYE_WALL, RETINA, TROCAR = 'eye_wall', 'retina', 'trocar'
# Needle points sampled for contacts, this far apart along the shaft [m].
CONTACT_SAMPLE_SPACING_M = 25e-6


@dataclass(frozen=True)
class Contact:
    """The needle touching part of the scene, at its deepest point."""

    body: str          # EYE_WALL, RETINA or TROCAR
    point: np.ndarray  # (3,) needle point in base [m]
    depth: float       # how far the needle surface is into the body [m]


def needle_points(T_base_tip, model: RobotModel | None = None,
                  spacing_m: float = CONTACT_SAMPLE_SPACING_M) -> np.ndarray:
    """Points along the needle shaft (N, 3) in base, from the tip backwards [m]."""
    m = model or default_model()
    T = np.asarray(T_base_tip, dtype=float)
    s = np.linspace(0.0, m.needle_length, int(m.needle_length / spacing_m) + 1)
    return T[:3, 3] - s[:, None] * T[:3, 2]


def contacts_at(q, scene: Scene, model: RobotModel | None = None) -> list[Contact]:
    """The needle's contacts at joints q (6,)."""
    m = model or default_model()
    return needle_contacts(needle_points(forward(q, m), m), scene, m.needle_diameter / 2)


def needle_contacts(points: np.ndarray, scene: Scene, needle_radius: float) -> list[Contact]:
    """Contacts of a needle (shaft points (N, 3), radius [m]) with the scene's bodies.

    Trocar: a shaft point within the cannula's length whose surface reaches past the
    bore (radial distance + needle radius > bore radius) while still overlapping the
    cannula's wall. Eye wall and retina: a shaft point whose surface lies in the
    wall's shell, outside the hole the cannula makes; retina if it is on the retina
    side of the eye, eye wall otherwise.
    """
    u = scene.trocar_axis
    relative = points - scene.trocar_outer
    axial = relative @ u                                              # [m] along the trocar
    radial = np.linalg.norm(relative - axial[:, None] * u, axis=1)  # [m] from its axis
    in_cannula_span = (axial >= 0.0) & (axial <= scene.trocar_length)
    contacts = []

    trocar_depth = radial + needle_radius - scene.trocar_bore_radius
    touching_trocar = in_cannula_span & (trocar_depth > 0) & \
        (radial - needle_radius < scene.trocar_outer_radius)
    _add_deepest(contacts, TROCAR, points, trocar_depth, touching_trocar)

    distance = scene.distance_from_centre(points)
    wall_depth = np.minimum(distance + needle_radius - scene.inner_radius,
                            scene.eye_radius - (distance - needle_radius))
    # The cannula fills the wall's hole; a needle surface within a needle radius of the
    # cannula's ends, inside its outline, is in the hole, not in the wall.
    in_hole = (axial >= -needle_radius) & (axial <= scene.trocar_length + needle_radius) & \
        (radial - needle_radius < scene.trocar_outer_radius)
    in_wall = (wall_depth > 0) & ~in_hole
    retina_side = scene.on_retina_side(points)
    _add_deepest(contacts, RETINA, points, wall_depth, in_wall & retina_side)
    _add_deepest(contacts, EYE_WALL, points, wall_depth, in_wall & ~retina_side)
    return contacts


def _add_deepest(contacts, body, points, depth, mask) -> None:
    if np.any(mask):
        index = int(np.argmax(np.where(mask, depth, -np.inf)))
        contacts.append(Contact(body, points[index].copy(), float(depth[index])))
