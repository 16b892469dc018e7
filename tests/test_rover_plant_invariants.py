"""RoverPlant.fmu against invariants of mechanics and the signs of the contact law.

The quantities (momentum, energy, dissipated power, contact-point velocities) are
computed by the independent reference ``support/rover_plant_reference.py`` from the
FMU's states (and, where named, from its force outputs); nothing here reads the
Modelica model's own bookkeeping.

* momentum: with g = 0 in the air, bogies swinging and wheels spinning, the carrier's
  linear momentum and its angular momentum about the composite CoG are conserved and
  the composite CoG (reference mass properties at q_b != 0) moves on a straight line;
* passivity: on the ground with contact damping, friction and steering resistance on and
  no actuator torque, the total energy never rises and its loss equals the integral of
  the power dissipated by the contact and steering laws;
* signs: wheels steered and driven for a turn about a given ICR give the yaw rate and
  speed of the rigid-body kinematics; left wheels faster than right turn the rover to the
  right; a sideways slide meets a lateral force that opposes it, and the rover stops;
* the drive axis on the ground follows (3.27), I_y der(omega) = T - r F_x, per wheel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from cosim.core.plant import FmuPlant
from cosim.rover.equilibrium_start import equilibrium_parameters

from support import rover_plant_reference as ref
from support.rover_plant_runs import STEP, ports, run

MP = ref.lumped_mass_properties()
MASSES = [MP.m_body] + list(MP.m_bogie)
INERTIAS = [MP.I_body] + list(MP.I_bogie)
M_TOTAL = float(sum(MASSES))
G = 9.81
STATE = ref.State.fmu_names()
N_STATE = len(STATE)
PP = ref.PlantParameters()


def momenta(s: ref.State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear momentum, angular momentum about the composite CoG and the composite CoG of
    the carrier (main body and bogies with their wheel units), from the reference's
    mass properties and complex-step Jacobians of its forward kinematics."""
    p, pdot = ref.p_from_state(s), ref.pdot_from_state(s)
    poses = ref.body_poses(MP, p)
    cog = sum(m * pose[0] for m, pose in zip(MASSES, poses)) / M_TOTAL
    linear, angular = np.zeros(3), np.zeros(3)
    for k in range(4):
        velocity = ref.complex_step_jacobian(lambda q: ref.body_poses(MP, q)[k][0], p) @ pdot
        rotation_rate = ref.complex_step_jacobian(lambda q: ref.body_poses(MP, q)[k][1], p) @ pdot
        R = poses[k][1]
        omega = ref._vee(rotation_rate @ R.T)
        Rq = R if k == 0 else R @ ref.bogie_rotation(k - 1, 0.0).T     # as in mass_matrix_lagrange
        linear += MASSES[k] * velocity
        angular += MASSES[k] * np.cross(poses[k][0] - cog, velocity) + Rq @ INERTIAS[k] @ Rq.T @ omega
    return linear, angular, cog


# ---------------------------------------------------------------- momentum in the air, g = 0
def test_momentum_is_conserved_in_the_air_without_gravity(rover_plant_fmu):
    """g = 0, 3 m above the ground, the carrier tumbling (v, w), the three bogies swinging
    from q_b = (0.2, -0.15, 0.1) rad (they reach 1.3 rad in 3 s: far from q_b = 0, where the
    mass properties were fitted) and the wheels spinning. No external force acts, so over
    3 s the linear momentum and the angular momentum about the composite CoG stay at their
    start values, and the CoG moves as cog(0) + P t / m.

    Tolerance 1e-9 of |P(0)| (9.6 kg m/s), |L(0)| (17 kg m^2/s) and 1e-9 m: the exact flow
    conserves them, RK4 at the 0.25 ms sub-step errs by about (h w)^4 with w < 1 rad/s
    (1e-16 per step) and round-off adds about 1e-16 per step over 12 000 sub-steps.
    A mass property of the FMU other than the reference's (a bogie CoM off by 1 mm) shows
    as momentum exchanged with the swinging bogies at the 1e-3 level."""
    start = {"g": 0.0, "z_start": 3.0, "v_start[1]": 0.1, "v_start[2]": -0.05, "v_start[3]": 0.02,
             "w_start[1]": 0.2, "w_start[2]": -0.3, "w_start[3]": 0.25,
             "qb_start[1]": 0.2, "qb_start[2]": -0.15, "qb_start[3]": 0.1,
             "qd_b_start[1]": 0.5, "qd_b_start[2]": -0.4, "qd_b_start[3]": 0.3}
    start |= {f"omega_start[{i}]": 0.5 * i for i in range(1, 7)}
    start |= {f"delta_dot_start[{i}]": 0.05 * (i - 3) for i in range(1, 7)}
    states = run(rover_plant_fmu, start, 3000, STATE)[::250]
    values = [momenta(ref.State.from_vector(x)) for x in states]
    p0, L0, c0 = values[0]
    assert np.max(np.abs(states[:, 12:15] - states[0, 12:15])) > 1.0, "the bogies swing far"
    for k, (p, L, c) in enumerate(values):
        t = 0.25 * k
        assert np.max(np.abs(p - p0)) < 1e-9 * np.linalg.norm(p0)
        assert np.max(np.abs(L - L0)) < 1e-9 * np.linalg.norm(L0)
        assert np.max(np.abs(c - (c0 + p0 * t / M_TOTAL))) < 1e-9


# ---------------------------------------------------------------- passivity on the ground
def _dissipated_power(pp: ref.PlantParameters, s: ref.State, F_N, F_x, F_y) -> np.ndarray:
    """Per wheel and term, the power the laws take out of the energy of ref.energy:
    normal (F_N - k_s d+) d', d' = -n.v (the spring part k_s d+ is the stored energy's);
    tangential F_x v_slip - F_y (t_y.v) (the work of F_x on the carrier and of -r F_x on the
    drive axis together, (3.27)); steering T_res,max tanh(k_delta d') d'. Every term is >= 0
    for the laws (3.69), (3.85), (3.86) and the steering resistance."""
    p, pdot = ref.p_from_state(s), ref.pdot_from_state(s)
    c = ref.contact(pp, s)
    velocity = ref.complex_step_jacobian(ref.contact_points, p) @ pdot
    d_dot = -np.einsum("ij,ij->i", c.normal, velocity)
    v_y = np.einsum("ij,ij->i", c.t_y, velocity)
    normal = (F_N - pp.k_s * np.maximum(c.sinkage, 0.0)) * d_dot
    tangential = F_x * c.v_slip - F_y * v_y
    steering = pp.T_res_max * np.tanh(pp.k_delta * s.delta_dot) * s.delta_dot
    return np.concatenate([normal, tangential, steering])


@pytest.mark.slow
def test_energy_loss_equals_the_dissipated_power_and_never_rises(rover_plant_fmu):
    """Passivity. From the flat-ground equilibrium, moving (v = (0.1, 0.05, 0) m/s, yaw rate
    0.2 rad/s, wheels at +-0.5 rad/s, steering axes turning), damping, friction and steering
    resistance at their defaults and every actuator torque 0, over 0.1-0.6 s (the first
    0.1 s, where the friction forces that set in at t = 0 excite the suspension faster than
    the 1 ms ticks resolve, is left out of the quadrature):

    * every dissipation term (normal damping, longitudinal and lateral friction, steering
      resistance), from the FMU's forces and the reference's contact-point velocities, is
      >= 0 at every tick (-1e-12 W for round-off);
    * the energy of ref.energy, every 20 ms, never rises, and E(t) - E(0) + int_0^t P dt = 0
      (the rover loses 2.7 J); the integral is Simpson's rule over the 1 ms ticks. The
      tolerance is the trapezoid rule's error bound sum_k dt^3/12 |P''(t_k)| (3.8e-6 J) with
      P'' from the sampled power's second differences, which the fourth-order Simpson rule
      stays far below (measured 1e-10 J) and the trapezoid rule meets with its leading
      error term (1.1 for the higher-order terms). A missing or mis-signed dissipation term
      (the smallest, the steering resistance, takes about 0.6 W) breaks the balance by more than
      1e-3 J."""
    start = equilibrium_parameters(rover_plant_fmu)
    start |= {"v_start[1]": 0.1, "v_start[2]": 0.05, "w_start[3]": 0.2}
    start |= {f"omega_start[{i}]": (-1) ** i * 0.5 for i in range(1, 7)}
    start |= {f"delta_dot_start[{i}]": 0.1 * i - 0.3 for i in range(1, 7)}
    pp = ref.PlantParameters.from_fmu(start)
    settle, n_ticks, every = 100, 500, 20
    out = run(rover_plant_fmu, start, settle + n_ticks, STATE + ports("F_c_N") + ports("F_c_x")
              + ports("F_c_y"))[settle:]
    power, energy = [], []
    for tick, row in enumerate(out):
        s = ref.State.from_vector(row[:N_STATE])
        power.append(_dissipated_power(pp, s, *row[N_STATE:].reshape(3, 6)))
        if tick % every == 0:
            energy.append(ref.energy(MP, pp, s))
    power, energy = np.array(power), np.array(energy)
    assert np.min(power) >= -1e-12
    assert np.max(np.diff(energy)) < 0
    total = power.sum(axis=1)
    simpson = np.concatenate([[0.0], cumulative_simpson(total, dx=STEP)])[::every]
    trapezoid = np.concatenate([[0.0], np.cumsum((total[1:] + total[:-1]) / 2 * STEP)])[::every]
    bound = np.sum(STEP ** 3 / 12 * np.abs(np.diff(total, 2)) / STEP ** 2)
    lost = energy[0] - energy[-1]
    assert lost > 1.0
    assert np.max(np.abs(energy - energy[0] + simpson)) < bound
    # the trapezoid rule's residual is its own Euler-Maclaurin term, dt^2/12 (P'(T) - P'(0)):
    # equal to the bound to higher order in dt (measured 3.81e-6 J against 3.80e-6 J)
    assert np.max(np.abs(energy - energy[0] + trapezoid)) < 1.1 * bound


# ---------------------------------------------------------------- signs and sizes of the contact law
def test_a_turn_about_an_icr_has_the_yaw_rate_of_the_rigid_body_kinematics(rover_plant_fmu):
    """Wheels steered so that every wheel heading is perpendicular to the line to an ICR
    2 m to the right of the CoG (delta_i = atan2 of w x (p_i - c)), each driven at
    |w x (p_i - c)|/r by the rate servo: left wheels faster than right, a turn to the
    right at w = -0.05 rad/s and V = 0.1 m/s. Started on that motion on flat ground, over
    2-3 s the yaw rate and the forward speed equal w and V; the rover slides outward
    (+y, to the left) so that the lateral friction (3.86) carries the centripetal force
    m V |w|.

    Tolerances: the slide needed for m V |w| at the lateral slip stiffness
    m g tan(phi_MS) k_vy is V |w| / (g tan(phi_MS) k_vy) = 0.19 mm/s, 1.9e-3 of V; yaw rate
    and speed deviate from the rigid-body kinematics by that fraction at most (measured
    4.3e-4 and 1.6e-4). The rover's lateral velocity equals that slide to 1 - cos(delta_max)
    = 10 % (the estimate takes every wheel's lateral axis along the rover's y; the steering
    angles reach 0.45 rad)."""
    radius, w = -2.0, -0.05
    speed = w * radius
    points = np.array([ref.rover_to_contact(i, np.zeros(3))[:3, 3] for i in range(6)])
    velocity = np.stack([-w * (points[:, 1] - radius), w * points[:, 0]], axis=1)   # w z x (p - c)
    delta = np.arctan2(velocity[:, 1], velocity[:, 0])
    omega = np.linalg.norm(velocity, axis=1) / ref.R_WHEEL
    assert np.all(omega[:3] > omega[3:]), "left wheels faster than right"
    start = equilibrium_parameters(rover_plant_fmu) | {"drive_mode": 1, "steer_mode": 1,
                                                        "v_start[1]": speed, "w_start[3]": w}
    start |= {f"delta_start[{i + 1}]": delta[i] for i in range(6)}
    start |= {f"omega_start[{i + 1}]": omega[i] for i in range(6)}
    command = np.concatenate([np.zeros(12), omega, delta])
    out = run(rover_plant_fmu, start, 3000, ports("w_r", 3) + ports("v_r", 3), lambda tick: command)
    yaw_rate, v_x, v_y = out[2000:, 2].mean(), out[2000:, 3].mean(), out[2000:, 4].mean()
    slide = speed * abs(w) / (G * math.tan(PP.phi_MS) * PP.k_vy)
    assert yaw_rate == pytest.approx(w, rel=slide / speed)
    assert v_x == pytest.approx(speed, rel=slide / speed)
    assert v_y == pytest.approx(slide, rel=1 - math.cos(np.max(np.abs(delta))))


def test_left_wheels_faster_than_right_turn_the_rover_right(rover_plant_fmu):
    """Skid steering: steering at 0, left wheels at 0.3 rad/s and right at 0.1 rad/s by the
    rate servos, on flat ground from rest. Over 2-3 s the rover turns right (w_z < 0) no
    faster than the rigid-body kinematics of the two wheel tracks without slip,
    (v_R - v_L)/B = -0.0208 rad/s with B = 1.2 m (the front and rear wheels must slide
    sideways, which resists the turn), and moves forward between the right and the left rim
    speeds (12.5 and 37.5 mm/s): with no other tangential force the longitudinal forces
    (3.85) sum to about 0, so some wheels slip forward and some backward (measured
    25.02 mm/s, the mean rim speed)."""
    left, right = 0.3, 0.1
    command = np.zeros(24)
    command[12:15], command[15:18] = left, right
    start = equilibrium_parameters(rover_plant_fmu) | {"drive_mode": 1, "steer_mode": 1}
    out = run(rover_plant_fmu, start, 3000, ports("w_r", 3) + ports("v_r", 3), lambda tick: command)
    yaw_rate, v_x = out[2000:, 2].mean(), out[2000:, 3].mean()
    track = 2 * ref.CONTACT_POINTS_NOTE[0, 1]
    kinematic = (right - left) * ref.R_WHEEL / track
    assert kinematic < yaw_rate < 0
    assert right * ref.R_WHEEL < v_x < left * ref.R_WHEEL


def test_a_sideways_slide_meets_an_opposing_lateral_force_and_stops(rover_plant_fmu):
    """From the flat-ground equilibrium with v_y = 0.1 m/s (a push to the left), wheels held at
    0 rad/s and steering at 0 by the servos, for 1 s:

    * at t = 0 the contact forces (inertial axes, from the s-frame outputs) sum to
      -m g tan(phi_MS) tanh(k_vy v_y) = -199 N across and 0 along and normal to the
      ground beyond m g: (3.86) with sum F_N = m g at the equilibrium (1e-9 relative);
    * the carrier's momentum (reference) changes by the impulse of the contact forces
      (Simpson over the ticks; tolerance the trapezoid error bound of the force, as in the
      passivity test), and at 1 s the lateral speed is below 1e-4 of the push (the slide
      decays like that of m v' = -m g tan(phi_MS) tanh(k_vy v): 4e-6 of v_y(0) after 1 s)."""
    v0 = 0.1
    start = equilibrium_parameters(rover_plant_fmu) | {"drive_mode": 1, "steer_mode": 1, "v_start[2]": v0}
    out = run(rover_plant_fmu, start, 1000, STATE + ports("F_s_x") + ports("F_s_y") + ports("F_s_z"))
    forces = []
    for row in out:
        s = ref.State.from_vector(row[:N_STATE])
        R = ref.rpy_matrix(s.rpy)
        forces.append(sum(R @ ref.bogie_rotation(ref.BOGIE_OF_WHEEL[i], s.q_b[ref.BOGIE_OF_WHEEL[i]])
                          @ row[N_STATE + np.array([i, 6 + i, 12 + i])] for i in range(6)))
    forces = np.array(forces)
    lateral = -M_TOTAL * G * math.tan(PP.phi_MS) * math.tanh(PP.k_vy * v0)
    assert forces[0] == pytest.approx([0.0, lateral, M_TOTAL * G], rel=1e-9, abs=1e-9 * M_TOTAL * G)
    p0, _, _ = momenta(ref.State.from_vector(out[0, :N_STATE]))
    p1, _, _ = momenta(ref.State.from_vector(out[-1, :N_STATE]))
    external = forces - np.array([0.0, 0.0, M_TOTAL * G])
    impulse = cumulative_simpson(external, dx=STEP, axis=0)[-1]
    bound = np.sum(STEP ** 3 / 12 * np.abs(np.diff(external, 2, axis=0)) / STEP ** 2, axis=0)
    assert np.all(np.abs(p1 - p0 - impulse) <= bound + 1e-12)
    assert abs(p1[1] / M_TOTAL) < 1e-4 * v0
    assert p0[1] == pytest.approx(M_TOTAL * v0, rel=1e-12)


# ---------------------------------------------------------------- drive axis on the ground (3.27)
@pytest.mark.parametrize("contact_model", [0, 1], ids=["synthesis", "terra"])
def test_drive_axis_on_the_ground_follows_3_27(rover_plant_fmu, contact_model):
    """On the ground, moving, with drive torque commands of +-20 N m (torque mode): per wheel
    der(omega) = (T - r F_x)/I_y (3.27) with T the limit of Table 5.3 at the wheel's rate
    (computed here) and F_x the FMU's longitudinal contact force, and
    der(delta_dot) = (T_steer - T_res,max tanh(k_delta delta_dot))/I_z (3.28), to 1e-12
    relative (one division: round-off). For the synthesis model F_x also equals (3.85) of the
    reference at the FMU's state (1e-10 N relative). Both models use r F_x as the axis' load
    (README: only Bekker-Wong takes the shear moment of the patch)."""
    start = equilibrium_parameters(rover_plant_fmu, parameters={f"contact_model[{i}]": contact_model
                                                                for i in range(1, 7)})
    start |= {"v_start[1]": 0.05, "w_start[3]": 0.05}
    start |= {f"omega_start[{i}]": 0.1 * i for i in range(1, 7)}
    start |= {f"delta_dot_start[{i}]": 0.04 * (i - 3) for i in range(1, 7)}
    torque = np.array([20.0, -20.0, 15.0, -10.0, 5.0, 20.0])
    steer = np.array([10.0, -5.0, 0.0, 3.0, -24.0, 8.0])
    names = ports("F_c_x") + ports("omega") + ports("delta_dot") + [f"der(omega[{i}])" for i in range(1, 7)] \
        + [f"der(delta_dot[{i}])" for i in range(1, 7)]
    with FmuPlant(rover_plant_fmu, STEP, start) as plant:
        plant.set_inputs(np.concatenate([torque, steer, np.zeros(12)]))
        for tick in range(50):                      # 50 ms into the motion
            plant.step(tick)
        values = plant.get(names)
        state = ref.State.from_vector(plant.get(STATE))
    F_x, omega, delta_dot, omega_dot, delta_ddot = values.reshape(5, 6)
    assert np.all(np.abs(F_x) > 1.0), "every wheel transmits a longitudinal force"

    def limit(command, rate, torque_max, rate_max):
        upper = torque_max * min(1.0, max(0.0, 1 - rate / rate_max))
        lower = -torque_max * min(1.0, max(0.0, 1 + rate / rate_max))
        return min(max(command, lower), upper)
    drive = np.array([limit(torque[i], omega[i], PP.T_drive_max, PP.omega_drive_max) for i in range(6)])
    steering = np.array([limit(steer[i], delta_dot[i], PP.T_steer_max, PP.rate_steer_max) for i in range(6)])
    assert np.allclose(omega_dot, (drive - ref.R_WHEEL * F_x) / PP.I_drive, rtol=1e-12, atol=1e-12)
    scrub = PP.T_res_max * np.tanh(PP.k_delta * delta_dot)
    assert np.allclose(delta_ddot, (steering - scrub) / PP.I_steer, rtol=1e-12, atol=1e-12)
    if contact_model == 0:
        assert np.allclose(F_x, ref.contact(ref.PlantParameters.from_fmu(start), state).F_x, rtol=1e-10, atol=1e-8)
