r"""The Social Force Model (SFM) of pedestrian motion, vectorized over agents with numpy.

Every pedestrian :math:`\alpha` at position :math:`x_\alpha` with velocity :math:`v_\alpha` feels an
acceleration (forces are per unit mass, in m/s^2) that is the sum of three terms (Helbing & Molnar
1995, "Social force model for pedestrian dynamics", Phys. Rev. E 51, 4282; equation numbers below
are theirs):

1. **Desired force** toward its own goal, relaxing the velocity to the desired one within the
   relaxation time :math:`\tau` (Eq. 2):

   .. math:: F^0_\alpha = \frac{v^0_\alpha e_\alpha - v_\alpha}{\tau},
             \qquad e_\alpha = \frac{g_\alpha - x_\alpha}{\lVert g_\alpha - x_\alpha \rVert}.

   So that a pedestrian *stops* at its goal instead of orbiting it, the desired speed is ramped
   down linearly inside ``arrival_radius``: :math:`v^0 \min(1, d / d_{arrive})` (our addition; H&M
   let pedestrians leave the scene at their destination).

2. **Pedestrian repulsion** from every other agent :math:`\beta`, the negative gradient of an
   exponential potential of the semi-minor axis :math:`b` of an ellipse that reaches ahead along
   :math:`\beta`'s step :math:`s_\beta = v_\beta \Delta t` (Eqs. 3-4):

   .. math:: f_{\alpha\beta} = -\nabla_{r_{\alpha\beta}} V_0 e^{-b/\sigma}, \qquad
             2b = \sqrt{(\lVert r_{\alpha\beta} \rVert + \lVert r_{\alpha\beta} - s_\beta \rVert)^2
             - \lVert s_\beta \rVert^2}, \qquad r_{\alpha\beta} = x_\alpha - x_\beta,

   which in closed form is

   .. math:: f_{\alpha\beta} = \frac{V_0}{\sigma} e^{-b/\sigma}
             \frac{\lVert r \rVert + \lVert r - s \rVert}{4b}
             \left(\hat r + \widehat{r - s}\right).

   For a standing :math:`\beta` this reduces to :math:`\frac{V_0}{\sigma} e^{-\lVert r
   \rVert/\sigma} \hat r`. Forces from behind are weakened by the field of view (Eqs. 7-8):
   weight 1 when :math:`e_\alpha \cdot (-f) \ge \lVert f \rVert \cos\varphi`, else :math:`c`.
   An agent with a zero heading (standing, or the robot at rest) sees all around (weight 1).

3. **Wall repulsion** from the nearest point of every wall segment :math:`B` (Eq. 5):

   .. math:: F_{\alpha B} = \frac{U_0}{R} e^{-\lVert r_{\alpha B} \rVert / R}\,\hat r_{\alpha B},
             \qquad r_{\alpha B} = x_\alpha - x_B^{\text{nearest}}.

The velocity is capped at :math:`v^{max}_\alpha = 1.3\, v^0_\alpha` (Eqs. 11-12).

The robot is one more agent: humans feel its repulsion like any pedestrian's (so humans react to
the robot), and the robot feels the humans' and walls' repulsion, but it has no desired force
(its goal-seeking comes from the policy). That robot force is what the environment calls the SFM
force on the robot.

Parameter sources (defaults of :class:`SocialForceParams`): :math:`V_0 = 2.1` m^2/s^2,
:math:`\sigma = 0.3` m, :math:`U_0 = 10` m^2/s^2, :math:`R = 0.2` m, :math:`2\varphi = 200°`,
:math:`c = 0.5`, desired speed :math:`v^0 \sim N(1.34, 0.26)` m/s and :math:`v^{max} = 1.3\, v^0`
are Helbing & Molnar (1995). Their simulations use :math:`\Delta t = 2` s; we use 0.4 s (the
default of the ``socialforce`` reference implementation by S. Kreiss), because on the segment from
:math:`\beta` to :math:`\beta + s_\beta` the semi-minor axis is :math:`b = 0` and the gradient
degenerates (it vanishes exactly head-on): with 2 s that segment is 2.7 m long, so two pedestrians
walking exactly head-on feel no repulsion at all once closer than 2.7 m. The relaxation time
:math:`\tau = 0.54` s is the value measured by Moussaid et al. (2009), "Experimental study of the
behavioural mechanisms underlying self-organization in human crowds", Proc. R. Soc. B 276, 2755
(H&M use 0.5 s).

Bodies: H&M treat pedestrians as points. Given body radii (the environment passes them), the
potentials are measured from contact instead, :math:`b - r_\alpha - r_\beta` and
:math:`\lVert r_{\alpha B} \rVert - r_\alpha` (as the body-size term
:math:`r_{\alpha\beta} - d_{\alpha\beta}` of Helbing, Farkas & Vicsek 2000), which is the same as
scaling :math:`V_0` by :math:`e^{(r_\alpha + r_\beta)/\sigma}`: with point potentials, 0.3 m discs
feel under 1 m/s^2 at contact and walk into each other and into the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_EPS = 1e-9


@dataclass(frozen=True)
class SocialForceParams:
    """Parameters of the Social Force Model (see the module docstring for sources)."""

    tau: float = 0.54
    """Relaxation time of the desired force, s (Moussaid et al. 2009)."""
    ped_strength: float = 2.1
    """V_0, strength of the pedestrian potential, m^2/s^2 (H&M 1995)."""
    ped_range: float = 0.3
    """sigma, range of the pedestrian potential, m (H&M 1995)."""
    step_time: float = 0.4
    """Delta t, how far ahead along the other's velocity the ellipse reaches, s (see module)."""
    wall_strength: float = 10.0
    """U_0, strength of the wall potential, m^2/s^2 (H&M 1995)."""
    wall_range: float = 0.2
    """R, range of the wall potential, m (H&M 1995)."""
    fov_half_angle: float = math.radians(100.0)
    """phi, half the field of view, rad (H&M 1995: 2 phi = 200 degrees)."""
    fov_weight: float = 0.5
    """c, weight of forces from outside the field of view (H&M 1995)."""
    max_speed_factor: float = 1.3
    """v_max / v_0 (H&M 1995)."""
    arrival_radius: float = 0.5
    """Distance to the goal inside which the desired speed ramps down to zero, m (ours)."""

    def __post_init__(self) -> None:
        for name in ("tau", "ped_range", "wall_range", "max_speed_factor", "arrival_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"SocialForceParams.{name} must be > 0, got {getattr(self, name)!r}"
                )
        for name in ("ped_strength", "step_time", "wall_strength"):
            if not getattr(self, name) >= 0:
                raise ValueError(
                    f"SocialForceParams.{name} must be >= 0, got {getattr(self, name)!r}"
                )
        if not 0 <= self.fov_weight <= 1:
            raise ValueError(
                f"SocialForceParams.fov_weight must be in [0, 1], got {self.fov_weight!r}"
            )
        if not 0 < self.fov_half_angle <= math.pi:
            raise ValueError(
                f"SocialForceParams.fov_half_angle must be in (0, pi], got {self.fov_half_angle!r}"
            )


@dataclass(frozen=True)
class SocialForces:
    """The SFM forces of one step, per unit mass (m/s^2)."""

    human_desired: np.ndarray
    """``[N, 2]`` desired force on each human."""
    human_social: np.ndarray
    """``[N, 2]`` repulsion on each human from the other humans and the robot."""
    human_wall: np.ndarray
    """``[N, 2]`` wall repulsion on each human."""
    robot_social: np.ndarray
    """``[2]`` repulsion on the robot from the humans (zero without a robot)."""
    robot_wall: np.ndarray
    """``[2]`` wall repulsion on the robot (zero without a robot)."""

    @property
    def human_total(self) -> np.ndarray:
        """``[N, 2]`` total force on each human."""
        return self.human_desired + self.human_social + self.human_wall

    @property
    def robot_total(self) -> np.ndarray:
        """``[2]`` total SFM force on the robot: the humans' and the walls' repulsion."""
        return self.robot_social + self.robot_wall


def _norm(v: np.ndarray) -> np.ndarray:
    return np.hypot(v[..., 0], v[..., 1])


def desired_force(
    positions: np.ndarray,
    velocities: np.ndarray,
    goals: np.ndarray,
    desired_speeds: np.ndarray,
    params: SocialForceParams,
) -> np.ndarray:
    """Desired force ``(v0 e - v) / tau`` toward each pedestrian's goal (H&M Eq. 2).

    Args:
        positions: ``[N, 2]`` pedestrian positions, m.
        velocities: ``[N, 2]`` velocities, m/s.
        goals: ``[N, 2]`` each pedestrian's goal, m.
        desired_speeds: ``[N]`` desired speeds v0, m/s.
        params: model parameters.

    Returns:
        ``[N, 2]`` forces, m/s^2. The desired speed ramps down to 0 inside ``arrival_radius``,
        so a pedestrian brakes and stops at its goal.
    """
    to_goal = goals - positions
    dist = _norm(to_goal)
    direction = to_goal / np.maximum(dist, _EPS)[:, None]
    speed = desired_speeds * np.minimum(1.0, dist / params.arrival_radius)
    return (speed[:, None] * direction - velocities) / params.tau


def pedestrian_repulsion(
    positions: np.ndarray,
    velocities: np.ndarray,
    headings: np.ndarray,
    params: SocialForceParams,
    radii: np.ndarray | None = None,
) -> np.ndarray:
    """Pairwise repulsion between agents (H&M Eqs. 3-4, 7-8).

    Args:
        positions: ``[M, 2]`` agent positions, m.
        velocities: ``[M, 2]`` velocities, m/s; agent b's step ``v_b * step_time`` shapes the
            ellipse that agent a feels.
        headings: ``[M, 2]`` unit desired directions of motion for the field of view; a zero row
            means the agent sees all around.
        params: model parameters.
        radii: ``[M]`` body radii, m; the potential is then measured from contact,
            ``V_0 exp(-(b - r_a - r_b) / sigma)``. None: point pedestrians, as in H&M.

    Returns:
        ``[M, M, 2]`` array ``f`` where ``f[a, b]`` is the force on agent a from agent b
        (``f[a, a] = 0``). Sum over axis 1 for the total repulsion on each agent.
    """
    r = positions[:, None, :] - positions[None, :, :]  # r[a, b] = x_a - x_b
    step = velocities[None, :, :] * params.step_time  # s_b, broadcast over a
    r_minus = r - step
    nr = _norm(r)
    nrm = _norm(r_minus)
    ns = _norm(step)
    total = nr + nrm
    b = 0.5 * np.sqrt(np.maximum(total * total - ns * ns, _EPS))
    grad_b = (total / (4.0 * b))[..., None] * (
        r / np.maximum(nr, _EPS)[..., None] + r_minus / np.maximum(nrm, _EPS)[..., None]
    )
    if radii is not None:
        b = b - (radii[:, None] + radii[None, :])
    magnitude = params.ped_strength / params.ped_range * np.exp(-b / params.ped_range)
    force = magnitude[..., None] * grad_b
    idx = np.arange(len(positions))
    force[idx, idx] = 0.0
    # Field of view: full weight when the other agent (direction -f) is ahead of a's heading.
    ahead = -np.einsum("ai,abi->ab", headings, force) >= _norm(force) * math.cos(
        params.fov_half_angle
    )
    weight = np.where(ahead, 1.0, params.fov_weight)
    return force * weight[..., None]


def segment_offsets(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Vectors from the nearest point of each segment to each point.

    Args:
        points: ``[N, 2]`` points.
        segments: ``[W, 2, 2]`` segments as (start, end) pairs.

    Returns:
        ``[N, W, 2]`` array ``x_n - nearest point of segment w``.
    """
    start = segments[None, :, 0, :]
    delta = segments[None, :, 1, :] - start
    rel = points[:, None, :] - start
    length_sq = np.maximum((delta * delta).sum(axis=-1), _EPS)
    t = np.minimum(np.maximum((rel * delta).sum(axis=-1) / length_sq, 0.0), 1.0)
    return rel - t[..., None] * delta


def wall_repulsion(
    positions: np.ndarray,
    segments: np.ndarray,
    params: SocialForceParams,
    radii: np.ndarray | None = None,
) -> np.ndarray:
    """Repulsion from the nearest point of every wall segment, summed (H&M Eq. 5).

    Args:
        positions: ``[N, 2]`` agent positions, m.
        segments: ``[W, 2, 2]`` wall segments, m.
        params: model parameters.
        radii: ``[N]`` body radii, m; the potential is then measured from contact,
            ``U_0 exp(-(d - r) / R)``. None: point pedestrians, as in H&M.

    Returns:
        ``[N, 2]`` forces, m/s^2, pointing away from the walls.
    """
    if len(segments) == 0:
        return np.zeros_like(positions)
    offsets = segment_offsets(positions, segments)
    dist = _norm(offsets)
    gap = dist if radii is None else dist - radii[:, None]
    magnitude = params.wall_strength / params.wall_range * np.exp(-gap / params.wall_range)
    return np.sum((magnitude / np.maximum(dist, _EPS))[..., None] * offsets, axis=1)


def headings_from(vectors: np.ndarray, min_norm: float = 1e-6) -> np.ndarray:
    """Unit vectors along ``vectors`` (``[N, 2]``); rows shorter than ``min_norm`` become zero."""
    n = _norm(vectors)
    return np.where((n > min_norm)[:, None], vectors / np.maximum(n, min_norm)[:, None], 0.0)


def social_forces(
    human_positions: np.ndarray,
    human_velocities: np.ndarray,
    human_goals: np.ndarray,
    human_speeds: np.ndarray,
    walls: np.ndarray,
    params: SocialForceParams,
    robot_position: np.ndarray | None = None,
    robot_velocity: np.ndarray | None = None,
    human_radius: float = 0.0,
    robot_radius: float = 0.0,
) -> SocialForces:
    """All SFM forces of one step on the humans and, if given, on the robot.

    The robot takes part in the pedestrian repulsion as one more agent (humans avoid it; it is
    pushed by them), with its velocity direction as its heading, but has no desired force.

    Args:
        human_positions: ``[N, 2]`` m.
        human_velocities: ``[N, 2]`` m/s.
        human_goals: ``[N, 2]`` each human's current goal, m.
        human_speeds: ``[N]`` desired speeds, m/s.
        walls: ``[W, 2, 2]`` wall segments, m.
        params: model parameters.
        robot_position: ``[2]`` m, or None for humans only.
        robot_velocity: ``[2]`` m/s (zero if None).
        human_radius: body radius of the humans, m; with ``robot_radius``, distances in the
            potentials are measured from contact (0: point pedestrians, as in H&M).
        robot_radius: body radius of the robot, m.

    Returns:
        The forces, per unit mass.
    """
    n = len(human_positions)
    desired = desired_force(human_positions, human_velocities, human_goals, human_speeds, params)
    if robot_position is None:
        positions, velocities = human_positions, human_velocities
        headings = headings_from(human_goals - human_positions)
        radii = np.full(n, float(human_radius))
    else:
        positions = np.empty((n + 1, 2))
        positions[:n] = human_positions
        positions[n] = robot_position
        velocities = np.zeros((n + 1, 2))
        velocities[:n] = human_velocities
        if robot_velocity is not None:
            velocities[n] = robot_velocity
        directions = np.empty((n + 1, 2))
        directions[:n] = human_goals - human_positions
        directions[n] = velocities[n]
        headings = headings_from(directions)
        radii = np.full(n + 1, float(human_radius))
        radii[n] = robot_radius
    use_radii = bool(radii.any())
    pairwise = pedestrian_repulsion(
        positions, velocities, headings, params, radii if use_radii else None
    )
    social = pairwise.sum(axis=1)
    wall = wall_repulsion(positions, walls, params, radii if use_radii else None)
    zero = np.zeros(2)
    return SocialForces(
        human_desired=desired,
        human_social=social[:n],
        human_wall=wall[:n],
        robot_social=zero if robot_position is None else social[n],
        robot_wall=zero if robot_position is None else wall[n],
    )


def cap_speed(velocities: np.ndarray, max_speeds: np.ndarray | float) -> np.ndarray:
    """Scales down every velocity row faster than its max speed (H&M Eq. 12)."""
    speed = _norm(velocities)
    scale = np.minimum(1.0, np.asarray(max_speeds) / np.maximum(speed, _EPS))
    return velocities * scale[..., None]


def integrate(
    positions: np.ndarray,
    velocities: np.ndarray,
    forces: np.ndarray,
    max_speeds: np.ndarray | float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """One semi-implicit Euler step: ``v += F dt`` (speed-capped), then ``x += v dt``.

    The environment integrates positions with pymunk (for contacts) and uses only the velocity
    half of this; the full step is for simulating humans on their own (and the tests).
    """
    new_vel = cap_speed(velocities + forces * dt, max_speeds)
    return positions + new_vel * dt, new_vel
