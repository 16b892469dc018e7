"""Independent numpy reference of the RoverPlant, written from the dissertation and the geometry note.

Nothing here is shared with ``fmus/modelica/RoverPlant.mo``: the kinematics
multiply the Denavit-Hartenberg matrices (2.22) of Table 3.1, the dynamics are
Lagrange's equations in the coordinates ``p = (r_0, rpy, q_b)`` with the
kinetic energy built from body Jacobians that are obtained by complex-step
differentiation of the forward kinematics, and the mass properties are lumped
from the part list below. (The plant uses generalized speeds in the rover
frame, block-wise assembled Jacobian products and a block elimination.)

Frames: x forward, y left, z up; rover frame r at the composite CoG for
``q_b = 0``; RPY ``0R_r = Rz(yaw) Ry(pitch) Rx(roll)`` (2.14). Wheels in the
order of (3.2): 1 LF, 2 LM, 3 LR, 4 RR, 5 RM, 6 RF; bogies 1 left, 2 rear,
3 right. SI units throughout.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

# ---------------------------------------------------------------- geometry note
PIVOTS = np.array([[0.36, 0.43, -0.26], [-0.59, 0.0, -0.26], [0.36, -0.43, -0.26]])
STEER_OFFSETS = np.array([[0.32, 0.17, -0.056], [-0.32, 0.17, -0.056], [-0.09, 0.60, -0.056],
                          [-0.09, -0.60, -0.056], [-0.32, -0.17, -0.056], [0.32, -0.17, -0.056]])
BOGIE_OF_WHEEL = (0, 0, 1, 1, 2, 2)
LEG = 0.28            # m, steering joint to contact point
R_WHEEL = 0.125       # m
CONTACT_POINTS_NOTE = np.array([[0.68, 0.60, -0.596], [0.04, 0.60, -0.596], [-0.68, 0.60, -0.596],
                                [-0.68, -0.60, -0.596], [0.04, -0.60, -0.596], [0.68, -0.60, -0.596]])

# ---------------------------------------------------------------- parts (estimates of the geometry note)
M_BODY, M_BOGIE_STRUCTURE, M_WHEEL_UNIT = 70.0, 4.0, 3.0   # kg, total 100 kg
I_BOGIE_STRUCTURE = (np.diag([0.01, 0.14, 0.14]),   # kg m^2, side bogie: 0.64 m beam along x
                     np.diag([0.48, 0.01, 0.48]),   # rear bogie: 1.2 m beam along y
                     np.diag([0.01, 0.14, 0.14]))
I_WHEEL_UNIT = np.diag([0.03, 0.03, 0.015])        # about its CoM, symmetric about the steering axis
THETA_COMPOSITE = np.diag([37.5, 37.5, 37.5])       # Table 5.1


def _parallel_axis(mass: float, offset: np.ndarray) -> np.ndarray:
    return mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))


@dataclasses.dataclass(frozen=True)
class MassProperties:
    m_body: float
    com_body: np.ndarray        # rover frame
    I_body: np.ndarray          # about com_body, rover axes
    m_bogie: np.ndarray         # (3,) bogie with its two wheel units
    com_bogie: np.ndarray       # (3, 3) relative to the pivot, rover axes at q_b = 0
    I_bogie: np.ndarray         # (3, 3, 3) about com_bogie


def lumped_mass_properties() -> MassProperties:
    """Bodies of the plant from the parts: a bogie structure has its CoM at the
    centroid of its pivot and its two steering joints, a wheel unit at the wheel
    centre (leg - r below the steering joint); the main body takes the rest so
    that the composite CoG is the origin and the composite inertia is
    THETA_COMPOSITE at q_b = 0."""
    m_b, com_b, I_b = [], [], []
    for j in range(3):
        wheels = [i for i in range(6) if BOGIE_OF_WHEEL[i] == j]
        structure = (STEER_OFFSETS[wheels[0]] + STEER_OFFSETS[wheels[1]]) / 3
        centres = [STEER_OFFSETS[i] + np.array([0, 0, -(LEG - R_WHEEL)]) for i in wheels]
        mass = M_BOGIE_STRUCTURE + 2 * M_WHEEL_UNIT
        com = (M_BOGIE_STRUCTURE * structure + M_WHEEL_UNIT * (centres[0] + centres[1])) / mass
        inertia = I_BOGIE_STRUCTURE[j] + _parallel_axis(M_BOGIE_STRUCTURE, structure - com)
        inertia = inertia + sum(I_WHEEL_UNIT + _parallel_axis(M_WHEEL_UNIT, c - com) for c in centres)
        m_b.append(mass), com_b.append(com), I_b.append(inertia)
    m_b, com_b, I_b = np.array(m_b), np.array(com_b), np.array(I_b)
    com_body = -sum(m_b[j] * (PIVOTS[j] + com_b[j]) for j in range(3)) / M_BODY
    others = sum(I_b[j] + _parallel_axis(m_b[j], PIVOTS[j] + com_b[j]) for j in range(3))
    I_body = THETA_COMPOSITE - others - _parallel_axis(M_BODY, com_body)
    return MassProperties(M_BODY, com_body, I_body, m_b, com_b, I_b)


def composite(mp: MassProperties, q_b=np.zeros(3)) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, CoG (rover frame) and inertia about the CoG of the rover at bogie angles q_b."""
    bodies = [(mp.m_body, mp.com_body, mp.I_body)]
    for j in range(3):
        R = bogie_rotation(j, q_b[j])
        bodies.append((mp.m_bogie[j], PIVOTS[j] + R @ mp.com_bogie[j], R @ mp.I_bogie[j] @ R.T))
    mass = sum(b[0] for b in bodies)
    cog = sum(b[0] * b[1] for b in bodies) / mass
    inertia = sum(b[2] + _parallel_axis(b[0], b[1] - cog) for b in bodies)
    return mass, cog, inertia


# ---------------------------------------------------------------- Table 3.1 as DH matrices (2.22)
def dh(theta, d, a, alpha):
    """Homogeneous transformation of one DH row (2.22); complex-safe."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0 * ct, sa + 0 * ct, ca + 0 * ct, d + 0 * ct],
                     [0 * ct, 0 * ct, 0 * ct, 1 + 0 * ct]])


HALF_PI = math.pi / 2


def rover_to_bogie(j: int) -> np.ndarray:
    """rT_bj from the two DH rows of Table 3.1 (r_{b2 r,y} enters with + so that
    the rear pivot is at +r_y; the printed table has -r_{b2r,y}, which is 0)."""
    x, y, z = PIVOTS[j]
    rows = {0: [(0, z, x, -HALF_PI), (0, y, 0, 0)],
            1: [(HALF_PI, z, y, -HALF_PI), (0, -x, 0, 0)],
            2: [(0, z, x, HALF_PI), (0, -y, 0, 0)]}[j]
    return dh(*rows[0]) @ dh(*rows[1])


def bogie_to_steer(i: int, q) -> np.ndarray:
    """bjT_si(q_bj) from Table 3.1 (right bogie: d = -r_{s b3,y} and alpha = -pi/2,
    so that the right steering frames, like the others, are parallel to the rover
    frame at q_b = 0; the printed signs mirror them)."""
    x, y, z = STEER_OFFSETS[i]
    j = BOGIE_OF_WHEEL[i]
    rows = {0: [(q, y, x, HALF_PI), (0, z, 0, 0)],
            1: [(q, -x, y, HALF_PI), (-HALF_PI, z, 0, 0)],
            2: [(q, -y, x, -HALF_PI), (0, z, 0, 0)]}[j]
    return dh(*rows[0]) @ dh(*rows[1])


def steer_to_contact(delta) -> np.ndarray:
    """siT_ci(q_si): rotation by the steering angle, LEG down the steering axis."""
    return dh(delta, -LEG, 0, 0)


def rover_to_contact(i: int, q_b, delta=0.0) -> np.ndarray:
    """rT_ci (3.2)."""
    j = BOGIE_OF_WHEEL[i]
    return rover_to_bogie(j) @ bogie_to_steer(i, q_b[j]) @ steer_to_contact(delta)


def bogie_rotation(j: int, q) -> np.ndarray:
    """Orientation of bogie j relative to the rover frame: rR_bj Rz(q) rR_bj'."""
    Rb = rover_to_bogie(j)[:3, :3]
    return Rb @ dh(q, 0, 0, 0)[:3, :3] @ Rb.T


def rpy_matrix(rpy) -> np.ndarray:
    """0R_r = Rz(yaw) Ry(pitch) Rx(roll) (2.14); complex-safe."""
    return dh(rpy[2], 0, 0, 0)[:3, :3] @ _rot_y(rpy[1]) @ dh(0, 0, 0, rpy[0])[:3, :3]


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, z = 1 + 0 * c, 0 * c
    return np.array([[c, z, s], [z, o, z], [-s, z, c]])


# ---------------------------------------------------------------- parameters of a run
@dataclasses.dataclass(frozen=True)
class PlantParameters:
    g: float = 9.81
    k_s: float = 1e5
    k_d: float = 6324.56
    phi_SS: float = math.radians(28.0)
    phi_MS: float = math.radians(15.0)
    k_vx: float = 10.0
    k_vy: float = 10.0
    I_drive: float = 5.40
    I_steer: float = 2.28
    T_drive_max: float = 30.0
    omega_drive_max: float = 1.0
    T_steer_max: float = 24.0
    rate_steer_max: float = 0.24
    T_res_max: float = 1.0
    k_delta: float = 10.0
    K_p_steer: float = 150.0
    K_d_steer: float = 40.0
    terrain: int = 0
    kink_position: float = -1.0
    kink_angle: float = math.radians(10.0)
    kink_width: float = 0.02
    kink2_position: float = 1e3
    kink2_turn: float = 0.0                   # change of the slope angle at the second kink
    uneven_amplitude: tuple = (0.02, 0.014, 0.01, 0.007, 0.005, 0.003)
    uneven_wavelength: tuple = (2.0, 1.26, 0.8, 0.5, 0.32, 0.2)
    uneven_seed: int = 1

    @classmethod
    def from_fmu(cls, values: dict) -> "PlantParameters":
        """Reference parameters for a dict of FMU parameter values (scalars only)."""
        names = {f.name for f in dataclasses.fields(cls)}
        simple = {k: v for k, v in values.items() if k in names}
        for k in ("terrain", "uneven_seed"):
            if k in simple:
                simple[k] = int(simple[k])
        return cls(**simple)


# ---------------------------------------------------------------- terrain
def seeded_uniform(seed: float, index: float) -> float:
    scaled = 43758.5453 * math.sin(12.9898 * seed + 78.233 * index)
    return scaled - math.floor(scaled)


def terrain(p: PlantParameters, x: float, y: float) -> tuple[float, float, float]:
    """Height z_g and gradient (dz/dx, dz/dy): level, then up to two rounded kinks in x
    (slope tan(kink_angle) after the first, tan(kink_angle + kink2_turn) after the second),
    plus the seeded sinusoids."""
    z = gx = gy = 0.0
    if p.terrain >= 1:
        second = p.kink_angle + p.kink2_turn
        w = p.kink_width
        for position, jump in ((p.kink_position, math.tan(p.kink_angle)),
                               (p.kink2_position, math.tan(second) - math.tan(p.kink_angle))):
            s = x - position
            z += jump * 0.5 * (s + w * np.logaddexp(s / w, -s / w))
            gx += jump * 0.5 * (1 + math.tanh(s / w))
    if p.terrain == 2:
        for k in range(6):
            heading = 2 * math.pi * seeded_uniform(p.uneven_seed, k + 1)
            phase = 2 * math.pi * seeded_uniform(p.uneven_seed, k + 7)
            kx = 2 * math.pi * math.cos(heading) / p.uneven_wavelength[k]
            ky = 2 * math.pi * math.sin(heading) / p.uneven_wavelength[k]
            arg = kx * x + ky * y + phase
            z += p.uneven_amplitude[k] * math.sin(arg)
            gx += p.uneven_amplitude[k] * kx * math.cos(arg)
            gy += p.uneven_amplitude[k] * ky * math.cos(arg)
    return z, gx, gy


# ---------------------------------------------------------------- state
@dataclasses.dataclass
class State:
    """The plant's state in its own coordinates (rover-frame generalized speeds)."""
    r_0: np.ndarray
    rpy: np.ndarray
    v_r: np.ndarray
    w_r: np.ndarray
    q_b: np.ndarray
    qd_b: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    omega: np.ndarray

    NAMES = (("r_0", 3), ("rpy", 3), ("v_r", 3), ("w_r", 3), ("q_b", 3), ("qd_b", 3),
             ("delta", 6), ("delta_dot", 6), ("omega", 6))

    @classmethod
    def fmu_names(cls) -> list[str]:
        return [f"{n}[{k + 1}]" for n, size in cls.NAMES for k in range(size)]

    @classmethod
    def from_vector(cls, values) -> "State":
        values, parts, at = np.asarray(values, dtype=float), {}, 0
        for name, size in cls.NAMES:
            parts[name] = values[at:at + size].copy()
            at += size
        return cls(**parts)

    def start_parameters(self) -> dict[str, float]:
        """FMU start parameters that put the plant into this state."""
        out = {"x_start": self.r_0[0], "y_start": self.r_0[1], "z_start": self.r_0[2],
               "roll_start": self.rpy[0], "pitch_start": self.rpy[1], "yaw_start": self.rpy[2]}
        for name, values in (("v_start", self.v_r), ("w_start", self.w_r), ("qb_start", self.q_b),
                             ("qd_b_start", self.qd_b), ("delta_start", self.delta),
                             ("delta_dot_start", self.delta_dot), ("omega_start", self.omega)):
            out.update({f"{name}[{k + 1}]": float(v) for k, v in enumerate(values)})
        return out


# ---------------------------------------------------------------- forward kinematics in p = (r_0, rpy, q_b)
def body_poses(mp: MassProperties, p) -> list[tuple[np.ndarray, np.ndarray]]:
    """(inertial CoM, inertial orientation) of the main body and the three bogies."""
    r0, R = p[0:3], rpy_matrix(p[3:6])
    poses = [(r0 + R @ mp.com_body, R)]
    for j in range(3):
        Q = bogie_rotation(j, p[6 + j])
        poses.append((r0 + R @ (PIVOTS[j] + Q @ mp.com_bogie[j]), R @ Q))
    return poses


def contact_points(p) -> np.ndarray:
    """Inertial positions of the six contact points (feet of the steering axes)."""
    r0, R = p[0:3], rpy_matrix(p[3:6])
    return np.array([r0 + R @ rover_to_contact(i, p[6:9])[:3, 3] for i in range(6)])


def complex_step_jacobian(f, p, h=1e-30) -> np.ndarray:
    """d f / d p of a complex-safe f, exact to round-off; shape f.shape + (len(p),)."""
    columns = []
    for k in range(len(p)):
        dp = np.zeros(len(p), dtype=complex)
        dp[k] = 1j * h
        columns.append(np.imag(f(np.asarray(p, dtype=complex) + dp)) / h)
    return np.stack(columns, axis=-1)


def _vee(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


def mass_matrix_lagrange(mp: MassProperties, p) -> np.ndarray:
    """M_L(p) of T = 1/2 pdot' M_L pdot: sum_k m_k Jc_k' Jc_k + Jw_k' Theta_0k Jw_k."""
    M = np.zeros((9, 9))
    inertias = [mp.I_body] + [mp.I_bogie[j] for j in range(3)]
    masses = [mp.m_body] + list(mp.m_bogie)
    for k in range(4):
        Jc = complex_step_jacobian(lambda q: body_poses(mp, q)[k][0], p)
        dR = complex_step_jacobian(lambda q: body_poses(mp, q)[k][1], p)
        Rk = body_poses(mp, p)[k][1]
        Jw = np.stack([_vee(dR[:, :, n] @ Rk.T) for n in range(9)], axis=1)
        # inertia about the CoM in inertial axes (I given in rover axes at q_b = 0)
        Rq = Rk if k == 0 else Rk @ bogie_rotation(k - 1, 0.0).T
        Theta0 = Rq @ inertias[k] @ Rq.T
        M += masses[k] * Jc.T @ Jc + Jw.T @ Theta0 @ Jw
    return M


def lagrange_accelerations(mp: MassProperties, p, pdot, Q, eps=1e-6) -> np.ndarray:
    """pddot from M_L pddot = Q + dT/dp - (dM_L/dt) pdot (central differences of M_L)."""
    M = mass_matrix_lagrange(mp, p)
    Mdot = (mass_matrix_lagrange(mp, p + eps * pdot) - mass_matrix_lagrange(mp, p - eps * pdot)) / (2 * eps)
    dT = np.array([pdot @ (mass_matrix_lagrange(mp, p + eps * e) - mass_matrix_lagrange(mp, p - eps * e)) @ pdot
                   / (4 * eps) for e in np.eye(9)])
    return np.linalg.solve(M, Q + dT - Mdot @ pdot)


# ---------------------------------------------------------------- conversions between p-dot and the plant's speeds
def _body_rate_matrix(rpy) -> np.ndarray:
    """E with rw_{r|0} = E(rpy) rpy_dot, from rR_0 * d(0R_r)/dt (not from (3.24))."""
    dR = complex_step_jacobian(rpy_matrix, np.asarray(rpy, dtype=float))
    R = rpy_matrix(rpy)
    return np.stack([_vee(R.T @ dR[:, :, n]) for n in range(3)], axis=1)


def pdot_from_state(s: State) -> np.ndarray:
    R = rpy_matrix(s.rpy)
    return np.concatenate([R @ s.v_r, np.linalg.solve(_body_rate_matrix(s.rpy), s.w_r), s.qd_b])


def p_from_state(s: State) -> np.ndarray:
    return np.concatenate([s.r_0, s.rpy, s.q_b])


# ---------------------------------------------------------------- contact model (3.67)-(3.69), (3.84)-(3.86)
@dataclasses.dataclass(frozen=True)
class Contact:
    point: np.ndarray      # (6, 3) inertial
    normal: np.ndarray     # (6, 3)
    t_x: np.ndarray        # (6, 3)
    t_y: np.ndarray        # (6, 3)
    sinkage: np.ndarray
    F_N: np.ndarray
    F_x: np.ndarray
    F_y: np.ndarray
    v_slip: np.ndarray
    z_g: np.ndarray

    def forces(self) -> np.ndarray:
        """(6, 3) inertial contact forces on the wheels."""
        return (self.F_x[:, None] * self.t_x + self.F_y[:, None] * self.t_y
                + self.F_N[:, None] * self.normal)


def contact(pp: PlantParameters, s: State) -> Contact:
    p, pdot = p_from_state(s), pdot_from_state(s)
    points = contact_points(p)
    J = complex_step_jacobian(contact_points, p)               # (6, 3, 9)
    velocities = J @ pdot
    R = rpy_matrix(s.rpy)
    out = {k: [] for k in ("normal", "t_x", "t_y", "sinkage", "F_N", "F_x", "F_y", "v_slip", "z_g")}
    for i in range(6):
        z_g, gx, gy = terrain(pp, points[i, 0], points[i, 1])
        cos_beta = 1 / math.sqrt(1 + gx * gx + gy * gy)
        n = cos_beta * np.array([-gx, -gy, 1.0])
        d = cos_beta * (z_g - points[i, 2])                               # (3.67)
        d_dot = -n @ velocities[i]                                        # (3.68)
        F_N = max(0.0, pp.k_s * d + pp.k_d * d_dot) if d > 0 else 0.0     # (3.69)
        heading = R @ rover_to_contact(i, s.q_b, s.delta[i])[:3, 0]
        t_x = heading - (heading @ n) * n
        t_x /= np.linalg.norm(t_x)
        t_y = np.cross(n, t_x)
        v_slip = s.omega[i] * R_WHEEL - t_x @ velocities[i]                # (3.84)
        F_x = F_N * math.tan(pp.phi_SS) * math.tanh(pp.k_vx * v_slip)     # (3.85)
        F_y = -F_N * math.tan(pp.phi_MS) * math.tanh(pp.k_vy * (t_y @ velocities[i]))  # (3.86)
        for k, v in (("normal", n), ("t_x", t_x), ("t_y", t_y), ("sinkage", d), ("F_N", F_N),
                     ("F_x", F_x), ("F_y", F_y), ("v_slip", v_slip), ("z_g", z_g)):
            out[k].append(v)
    return Contact(point=points, **{k: np.array(v) for k, v in out.items()})


# ---------------------------------------------------------------- rigid-body accelerations in the plant's speeds
def accelerations(mp: MassProperties, pp: PlantParameters, s: State) -> dict[str, np.ndarray]:
    """der(v_r), der(w_r), der(qd_b) from Lagrange's equations with gravity and contact forces."""
    p, pdot = p_from_state(s), pdot_from_state(s)
    masses = [mp.m_body] + list(mp.m_bogie)
    Q = np.zeros(9)
    for k in range(4):
        Jc = complex_step_jacobian(lambda q: body_poses(mp, q)[k][0], p)
        Q += Jc.T @ np.array([0, 0, -masses[k] * pp.g])
    c = contact(pp, s)
    Jp = complex_step_jacobian(contact_points, p)
    Q += sum(Jp[i].T @ c.forces()[i] for i in range(6))
    pddot = lagrange_accelerations(mp, p, pdot, Q)
    # back to rover-frame speeds: v = R' r0dot, w = E(rpy) rpydot
    eps = 1e-6
    R = rpy_matrix(s.rpy)
    dR = complex_step_jacobian(rpy_matrix, s.rpy) @ pdot[3:6]
    v_dot = dR.T @ pdot[0:3] + R.T @ pddot[0:3]
    E = _body_rate_matrix(s.rpy)
    E_dot = (_body_rate_matrix(s.rpy + eps * pdot[3:6]) - _body_rate_matrix(s.rpy - eps * pdot[3:6])) / (2 * eps)
    w_dot = E_dot @ pdot[3:6] + E @ pddot[3:6]
    return {"v_r": v_dot, "w_r": w_dot, "qd_b": pddot[6:9]}


# ---------------------------------------------------------------- energy
def energy(mp: MassProperties, pp: PlantParameters, s: State) -> float:
    """Kinetic + gravitational + contact-spring energy of the carrier (body and bogies),
    plus the kinetic energy of the drive and steering axes."""
    p, pdot = p_from_state(s), pdot_from_state(s)
    kinetic = 0.5 * pdot @ mass_matrix_lagrange(mp, p) @ pdot
    masses = [mp.m_body] + list(mp.m_bogie)
    potential = sum(masses[k] * pp.g * pose[0][2] for k, pose in enumerate(body_poses(mp, p)))
    c = contact(pp, s)
    spring = 0.5 * pp.k_s * np.sum(np.maximum(c.sinkage, 0.0) ** 2)
    axes = 0.5 * pp.I_drive * s.omega @ s.omega + 0.5 * pp.I_steer * s.delta_dot @ s.delta_dot
    return float(kinetic + potential + spring + axes)


# ---------------------------------------------------------------- quasi-static normal forces (3.70)-(3.76)
def quasi_static_normal_forces(mp: MassProperties, pp: PlantParameters, rpy, q_b,
                               normals=None, form: str = "rigid bogies") -> np.ndarray:
    """F_N,i of (3.76) from the nine balances (3.70), (3.71), (3.73), (3.74).

    Unknowns: the vertical forces F_g,bj between body and bogie j and the
    vertical contact forces F_g,ci; all forces along e_z0 (3.72), (3.75).

    ``form="dissertation"``: as printed. The weight m_r*g acts at the rover frame
    origin, the bogies are massless, and the moment balance (3.73) takes the
    bogie forces at the pivots r_{bj|r}.

    ``form="rigid bogies"``: the same nine balances for the plant's bodies. A
    bogie joint is free about its own axis only and carries moments about the
    other two, so (3.73) is the moment of the contact forces at the contact
    points (with the whole weight at the composite CoG); (3.70) balances the
    main body's weight by the F_g,bj, and (3.71), (3.74) add the weight of bogie j
    (with its wheel units) at its CoM. The plant holds 30 % of its mass in the
    bogies, and the rear pivot is 0.09 m ahead of the rear contact points, which
    is what separates the two forms (up to 9 % here).

    ``normals`` (6, 3) are the terrain normals for cos(beta_i) in (3.76);
    default: the steering axes, as in (3.75).
    """
    R = rpy_matrix(rpy)
    e_z = R.T @ np.array([0, 0, 1.0])            # r_e_z0 (3.72)
    rigid = form == "rigid bogies"
    if form not in ("rigid bogies", "dissertation"):
        raise ValueError(form)
    m_total, cog, _ = composite(mp, q_b)
    m_bogie = mp.m_bogie if rigid else np.zeros(3)
    contacts = np.array([rover_to_contact(i, q_b)[:3, 3] for i in range(6)])
    A, b = np.zeros((9, 9)), np.zeros(9)
    # unknowns 0..2: F_g,bj, 3..8: F_g,ci
    A[0, 0:3] = 1
    b[0] = (m_total - np.sum(m_bogie)) * pp.g                  # (3.70)
    for j in range(3):                                         # (3.71)
        A[1 + j, j] = 1
        b[1 + j] = -m_bogie[j] * pp.g
        for i in range(6):
            if BOGIE_OF_WHEEL[i] == j:
                A[1 + j, 3 + i] = -1
    if rigid:                                                  # (3.73): 0-frame x and y, about the origin
        for i in range(6):
            A[4:6, 3 + i] = (R @ np.cross(contacts[i], e_z))[:2]
        b[4:6] = (R @ np.cross(cog, e_z))[:2] * m_total * pp.g
    else:
        for j in range(3):
            A[4:6, j] = (R @ np.cross(PIVOTS[j], e_z))[:2]
    for j in range(3):                                         # (3.74) about each bogie axis
        Q = bogie_rotation(j, q_b[j])
        axis = Q @ rover_to_bogie(j)[:3, 2]
        for i in range(6):
            if BOGIE_OF_WHEEL[i] == j:
                A[6 + j, 3 + i] = axis @ np.cross(contacts[i] - PIVOTS[j], e_z)
        b[6 + j] = axis @ np.cross(Q @ mp.com_bogie[j], e_z) * m_bogie[j] * pp.g
    F_g = np.linalg.solve(A, b)[3:]
    steer_axes = np.array([R @ rover_to_contact(i, q_b)[:3, 2] for i in range(6)])
    n = steer_axes if normals is None else np.asarray(normals)
    return n[:, 2] * F_g                                       # (3.76): <e_z0, e_zc> F_g,ci
