model SingleWheelRig
  "Single-wheel test rig: one rigid wheel carrying a carriage that is free in x and z, on a 2-D kinked terrain; contact by the synthesis model (dissertation Sec. 3.7), TerRA (Sec. 3.6) or Bekker-Wong (Sec. 3.5.2)"

  /* Contact models (parameter contact_model):
     0  synthesis model (3.67)-(3.69), (3.85): spring-damper normal force,
        tanh of the slip velocity; starts in static equilibrium (default; the
        numbers are those of the model before the soil models were added).
     1  TerRA (3.41)-(3.66), package TerRA: elasto-plastic normal force with
        hysteresis, slip-sinkage, outward sinkage rate, shear-length traction,
        passive earth-pressure resistance under a PI law with anti-windup.
     2  Bekker-Wong (3.32)-(3.40), package BekkerWong: stresses integrated over
        the contact patch by 16-point Gauss-Legendre; the normal force carries a
        damper bw_d_damp*d_dot so that the wheel settles on the sinkage its load
        gives; the drive axis feels the shear moment (sigma is radial).
     3  SCM, the 2.5D soil grid of fmus/scm (docs/scm.md) on the soil bw_*,
        computed by the FMU runtime: the model exports the wheel body
        (scm_centre .. scm_omega) and the runtime writes the soil's force and
        torque about the centre (scm_force, scm_torque) before each derivative
        evaluation; F_x, F_N are that force on the ground's tangent and normal.
     The soil models start with the wheel at rest, its rim h_drop above the
     ground (the drop of Sec. 3.6.3). The five TerRA states stay 0 for the other
     models; the other models' expensive terms are not evaluated.

     TerRA as implemented (reading of the printed equations):
     - signs: d_out >= 0 is an outward rate, subtracted from the peak and the
       non-effective sinkage rates ((3.58), (3.59) with the minus the text
       describes); F_x is the force on the wheel, F_tr*tanh(v_sl/k_v) minus the
       limited resistance ((3.66) prints the force on the ground);
     - the hysteresis (3.43)/(3.59) is a continuous state d_peak; the force uses
       the peak in effect max(d_peak, d_eff), and on the virgin curve
       der(d_peak) = max(der(d_eff), 0) + (d_eff - d_peak)/terra_T_peak (the
       second term removes integration drift);
     - (3.57) and (3.58): the remaining outward rate fades out as d_nEff -> 0
       (terra_d_guard), so d_nEff stays >= 0; (3.53) is 0 below d*;
     - (3.48) is gated by contact and sets in over terra_F_ramp of spring force
       (a touchdown would otherwise be a force step that RK4 integrates to
       first order only); slip-sinkage and the shear length grow only in
       contact;
     - (3.63): tau_max*w*x_e = F_N*tan(phi) + c*w*l (sigma = F_N/(w*l)); the
       printed second case has a sign slip in its last term (-exp(-j_m/k_j)
       for +exp(-j_m/k_j), which makes both cases meet at x_m = x_e);
     - (3.62): the target (v/v_sl)*j_m with |v_sl| >= terra_v_min, not below 0.
       j_m grows without bound under steady slip and x_m lags its ramp by
       T_xm*v, so slip and sinkage settle with a tail fading like T_xm/t.

     TerRA parameter set: the dissertation's set ([Bar18]) is not available.
     A loose, dry, cohesionless sand, tuned on this rig until the behaviour of
     Sec. 3.6.3 appeared (tests/test_terramechanics.py checks it):
     - virgin curve k_s*d^k_exp = Bekker's rigid-wheel load-sinkage law
       W = (3 - n)*(k_c + b*k_phi)*sqrt(2*r)/3 * d^((2n+1)/2) for Wong's dry sand
       (n = 1.1, k_c = 0.99 kN/m^2.1, k_phi = 1528.43 kN/m^3.1, the set of
       contact_model = 2) on this wheel (r = 0.125 m, b = 0.12 m): k_exp = 1.6,
       k_s = 58394, so d* = 25.4 mm, next to the Bekker-Wong model's 25.1 mm;
     - elastic layer k_el = 2e5 N/m, the order of Wong's unloading stiffness of
       sand (k_u = A_u*d, A_u = 503 MN/m^4, over a 0.12 m x 0.17 m patch at
       d = 30 mm: 3e5 N/m): a 1-2 mm elastic layer, the rest of a drop plastic;
     - phi = 28 deg (the synthesis model's sand-sand angle), c = 0 (dry loose
       sand is cohesionless, as (3.54) assumes), rho = 1500 kg/m^3 (loose sand);
     - k_j = 40 mm: Wong's 25 mm for loose sand belongs to (3.34) along a rim;
       on TerRA's straight patch 40 mm gives the slow traction build-up of
       Fig. 3.9 (the wheel spins at about 80 % slip for 0.5 s before it moves);
     - (3.64) is printed per unit width; b_res = 1 m uses it as printed (Rankine
       pressure on the 0.12 m rim alone would be 8 times smaller; the bulldozed
       pile and the 3-D wedge make up part of that). b_res sets the balance of
       Sec. 3.6.3, from a steady-state analysis of the model: F_res(d*) = 13 N;
       the resistance after the drop (30 N at 38 mm) holds the wheel until the
       traction is built up; on level ground the wheel rolls at 16 % slip, on
       8 deg at 35 % with at most 13 N of traction to spare, on 20 deg the
       traction falls short by at least 24 N at every slip;
     - slip-sinkage k_sls,max = 0.15 (15 mm of sinkage per 100 mm of slip
       length), linear (k_sls,exp = 1), vanishing at k_sls,0 = 80 mm, about
       2/3 of the radius; more of it removes the 8 deg equilibrium;
     - damping ratio k_d = 0.2 of (3.48): less lets the stiff elastic layer,
       undamped when unloading, ring for seconds after the drop; more damps the
       drop before it compacts the soil;
     - T_xm = 1 s, k_v = 5 mm/s (below the 5-30 mm/s slip velocities of the
       run), PI k_P = 20 s/m, k_I = 10 1/s, k_aw = 1: stable with RK4 at 1 ms;
     - drop height h_drop = 50 mm: 38 mm of sinkage after the drop, 1.5 d*. */

  // Wheel and carriage
  parameter Real r_wheel(unit="m") = 0.125 "Wheel radius";
  parameter Real m_load(unit="kg") = 16.67 "Carriage mass carried by the wheel (a sixth of the 100 kg rover)";
  parameter Real I_drive(unit="kg.m2") = 5.40 "Wheel inertia about the drive axis, actuator side with gearing";
  parameter Real g(unit="m/s2") = 9.81 "Gravitational acceleration";

  // Contact (3.69), (3.85)
  parameter Real k_s(unit="N/m") = 1e5 "Normal contact stiffness";
  parameter Real k_d(unit="N.s/m") = 6324.56 "Normal contact damping, 2*sqrt(k_s*100 kg): the rover's per-wheel value";
  parameter Real phi_SS(unit="rad") = 0.488692190558412 "Sand-sand friction angle (28 deg)";
  parameter Real k_vx(unit="s/m") = 10 "Slip-velocity scaling of the longitudinal tanh";

  // Contact model selection
  parameter Integer contact_model(min = 0, max = 3) = 0 "Contact model: 0 = synthesis model (3.67)-(3.69), (3.85); 1 = TerRA (3.41)-(3.66); 2 = Bekker-Wong (3.32)-(3.40); 3 = SCM on the runtime's soil grid (docs/scm.md)";
  parameter Real b_wheel(unit="m") = 0.12 "Wheel width (ExoMars wheel), for the soil models";
  parameter Real h_drop(unit="m") = 0.05 "Soil models: height of the rim above the ground at t = 0 (released at rest)";

  // Soil: TerRA terra_* (contact_model = 1, loose dry sand; reasons in the comment at the top) and
  // Bekker-Wong bw_* (contact_model = 2, Wong's dry sand, [Won08] Table 2.3), passed to the contact
  extends SoilParameters;
  WheelContact wheel(contact_model = contact_model, r_wheel = r_wheel, b_wheel = b_wheel, m_wheel = m_load, g = g,
    k_s = k_s, k_d = k_d, mu_x = tan(phi_SS), k_vx = k_vx,
    terra_k_s = terra_k_s, terra_k_exp = terra_k_exp, terra_k_el = terra_k_el, terra_k_d = terra_k_d, terra_phi = terra_phi,
    terra_coh = terra_coh, terra_rho = terra_rho, terra_k_j = terra_k_j, terra_T_xm = terra_T_xm, terra_k_v = terra_k_v,
    terra_k_sls_max = terra_k_sls_max, terra_k_sls_0 = terra_k_sls_0, terra_k_sls_exp = terra_k_sls_exp, terra_b_res = terra_b_res,
    terra_k_P = terra_k_P, terra_k_I = terra_k_I, terra_k_aw = terra_k_aw, terra_T_peak = terra_T_peak, terra_d_guard = terra_d_guard,
    terra_v_min = terra_v_min, terra_l_min = terra_l_min, terra_F_ramp = terra_F_ramp,
    bw_n = bw_n, bw_k_c = bw_k_c, bw_k_phi = bw_k_phi, bw_coh = bw_coh, bw_phi = bw_phi, bw_k_j = bw_k_j, bw_d_damp = bw_d_damp,
    bw_v_eps = bw_v_eps, bw_F_ramp = bw_F_ramp) "Contact of the wheel: the law of contact_model with this rig's parameters";

  // SCM soil (contact_model = 3): the runtime's grid (fmus/scm, docs/scm.md) on the soil bw_*, with the
  // node stiffness and damping of Project Chrono's SCM demos
  parameter Real scm_cell(unit="m", min = 0.001, max = 0.1) = 0.01 "SCM grid cell";
  parameter Real scm_K(unit="Pa/m", min = 0) = 2e8 "SCM elastic stiffness K of a node";
  parameter Real scm_R(unit="Pa.s/m", min = 0) = 3e4 "SCM damping R of a node";
  parameter Real scm_R_shear(unit="Pa.s/m", min = 0) = 3e4 "SCM viscous shear of a node against its tangential slip, capped at the Mohr-Coulomb limit (docs/scm.md; 0: the Janosi-Hanamoto spring alone, undamped for small sways)";
  parameter Integer scm_grousers(min = 0, max = 100) = 0 "SCM: grousers (0: smooth rim)";
  parameter Real scm_grouser_height(unit="m", min = 0, max = 0.1) = 0.01 "SCM: grouser height above the rim";
  parameter Real scm_grouser_thickness(unit="m", min = 0, max = 0.1) = 0.004 "SCM: grouser thickness";
  parameter Integer scm_bulldozing(min = 0, max = 1) = 0 "SCM: 1 raises the compacted soil volume at the rut rims";
  parameter Integer scm_coupling(min = 0, max = 1) = 0 "SCM: 0 = the grid at every RK4 stage; 1 = once per sub-step, held over its stages (zero-order hold, about 3 times cheaper)";
  // Terrain
  parameter Real alpha_0(unit="rad") = 0 "Slope angle before kink 1";
  parameter Real alpha_1(unit="rad") = 0 "Slope angle between kink 1 and kink 2";
  parameter Real alpha_2(unit="rad") = 0 "Slope angle after kink 2";
  parameter Real x_kink1(unit="m") = 1e3 "Position of kink 1";
  parameter Real x_kink2(unit="m") = 2e3 "Position of kink 2";
  parameter Real w_kink(unit="m") = 0.02 "Transition length of each rounded kink";
  parameter Real tan_alpha_0(unit="1") = tan(alpha_0) "tan(alpha_0), derived";
  parameter Real tan_alpha_1(unit="1") = tan(alpha_1) "tan(alpha_1), derived";
  parameter Real tan_alpha_2(unit="1") = tan(alpha_2) "tan(alpha_2), derived";
  // the initial surface of the SCM grid: Terrain.height as the runtime evaluates it (fmus/runtime/cosim_soil.c)
  parameter Real scm_height_t0(unit="1") = tan_alpha_0 "SCM surface: slope tangent before kink 1";
  parameter Real scm_height_j1(unit="1") = tan_alpha_1 - tan_alpha_0 "SCM surface: slope change at kink 1";
  parameter Real scm_height_x1(unit="m") = x_kink1 "SCM surface: position of kink 1";
  parameter Real scm_height_j2(unit="1") = tan_alpha_2 - tan_alpha_1 "SCM surface: slope change at kink 2";
  parameter Real scm_height_x2(unit="m") = x_kink2 "SCM surface: position of kink 2";
  parameter Real scm_height_w(unit="m") = w_kink "SCM surface: transition length of the kinks";

  // Drive
  parameter Integer drive_mode(min = 0, max = 1) = 0 "Drive mode: 0 = torque input T_cmd, 1 = PI rate servo on omega_cmd";
  parameter Real K_p(unit="N.m.s/rad") = 200 "Servo proportional gain";
  parameter Real K_i(unit="N.m/rad") = 400 "Servo integral gain (no anti-windup)";
  parameter Real T_max(unit="N.m") = 30 "Drive actuator torque limit";

  // Initial state: at rest in static equilibrium on the ground
  parameter Real x_start(unit="m") = 0 "Initial horizontal wheel centre position";
  parameter Real vx_start(unit="m/s") = 0 "Initial horizontal velocity";
  parameter Real omega_start(unit="rad/s") = 0 "Initial wheel rate";
  parameter Real z_start(unit="m") = Terrain.height(x_start, tan(alpha_0), tan(alpha_1) - tan(alpha_0), x_kink1, tan(alpha_2) - tan(alpha_1), x_kink2, w_kink) + r_wheel - (if contact_model == 0 then m_load*g/k_s else -h_drop)
    "Initial wheel centre height: synthesis model vertical penetration m_load*g/k_s below the rim-on-ground height (exact on flat ground); soil models h_drop above it";

  input Real T_cmd(unit="N.m", start=0) "Drive torque command (drive_mode = 0)";
  input Real omega_cmd(unit="rad/s", start=0) "Wheel rate command (drive_mode = 1)";
  input Real F_resist(unit="N", start=0) "Constant horizontal force on the carriage against +x";

  output Real x(unit="m", start=x_start, fixed=true) "Horizontal wheel centre position";
  output Real z(unit="m", start=z_start, fixed=true) "Vertical wheel centre position";
  output Real vx(unit="m/s", start=vx_start, fixed=true) "Horizontal wheel centre velocity";
  output Real vz(unit="m/s", start=0, fixed=true) "Vertical wheel centre velocity";
  output Real omega(unit="rad/s", start=omega_start, fixed=true) "Wheel rate";
  output Real v_sl(unit="m/s") "Slip velocity omega*r - v_t (3.84)";
  output Real sinkage(unit="m") "Sinkage d along the ground normal (3.67)";
  output Real F_N(unit="N") "Normal contact force (3.69)";
  output Real F_x(unit="N") "Longitudinal contact force along the ground tangent (3.85)";
  output Real z_ground(unit="m") "Terrain height under the wheel centre";
  output Real beta(unit="rad") "Ground slope angle at the wheel";
  output Real T_drive(unit="N.m") "Actual (limited) drive torque";
  output Real sinkage_eff(unit="m") "Effective sinkage d_eff (3.41): TerRA's compaction sinkage, the whole sinkage for the other models";
  output Real sinkage_nEff(unit="m") "Non-effective (slip-) sinkage d_nEff (3.41): TerRA only, else 0";

  Real xi(unit="rad", start=0, fixed=true) "Servo integrator state, integral of omega_cmd - omega";

  // TerRA states (0 for the other contact models)
  Real d_nEff(unit="m", start=0, fixed=true) "TerRA non-effective sinkage d_nEff (3.58)";
  Real d_peak(unit="m", start=0, fixed=true) "TerRA peak sinkage d_peak (3.43), (3.59)";
  Real j_m(unit="m", start=0, fixed=true) "TerRA shear length j_m, integral of the slip velocity (3.61)";
  Real x_m(unit="m", start=0, fixed=true) "TerRA shear point x_m (3.62)";
  Real s_res(unit="N.m", start=0, fixed=true) "TerRA integrator of the resistance PI law (3.65)";
  Real wheel_angle(unit="rad", start=0, fixed=true) "Rotation of the wheel about its axis, integral of omega (SCM grousers)";
  // SCM soil port (inertial axes, x forward, y along the axle, z up; docs/scm.md, "Wiring"): the wheel
  // body the runtime's grid sees and the wrench it writes back at every derivative evaluation when
  // contact_model = 3 (not FMI inputs)
  input Real scm_force[1, 3](each unit="N", each start = 0) "SCM: force of the soil on the wheel (runtime)";
  input Real scm_torque[1, 3](each unit="N.m", each start = 0) "SCM: torque of the soil about the wheel centre (runtime)";
  Real scm_centre[1, 3](each unit="m") "SCM: wheel centre";
  Real scm_axis[1, 3](each unit="1") "SCM: spin axis";
  Real scm_angle[1](each unit="rad") "SCM: rotation of the wheel about its axis";
  Real scm_velocity[1, 3](each unit="m/s") "SCM: velocity of the wheel centre";
  Real scm_omega[1, 3](each unit="rad/s") "SCM: angular velocity of the wheel";

  // Local variables: the dynamics read only these. Each output above is an alias
  // of one of them (rumoca 0.9.13 evaluates outputs before locals and may freeze
  // the if-branch of a function call that defines an output; see README.md,
  // "Modelling rules"). The outputs are copies "y = 1.0*local": with them
  // rumoca's equation order is a dependency order and one evaluation pass
  // suffices (plain aliases pulled the aliased locals ahead of their inputs).
  Real ground_slope(unit="1") "Ground slope dz_g/dx under the wheel";
  Real ground_height(unit="m") "Terrain height z_g under the wheel centre";
  Real ground_angle(unit="rad") "Ground slope angle beta";
  Real cos_beta(unit="1") "cos(beta) = 1/sqrt(1 + slope^2)";
  Real sin_beta(unit="1") "sin(beta) = slope*cos(beta)";
  Real penetration(unit="m") "Sinkage d along the ground normal (3.67)";
  Real penetration_rate(unit="m/s") "Sinkage rate d_dot (3.68)";
  Real tangential_speed(unit="m/s") "Contact point velocity v_t along the ground tangent";
  Real slip_velocity(unit="m/s") "Slip velocity omega*r - v_t (3.84), (3.50)";
  Real omega_error(unit="rad/s") "Wheel rate error omega_cmd - omega";
  Real T_selected(unit="N.m") "Drive torque before the actuator limit";
  Real drive_torque(unit="N.m") "Actual (limited) drive torque";
  Real force_tangent(unit="N") "Contact force along the ground tangent: the law's (3.85), (3.66), (3.35); SCM's projected";
  Real force_normal(unit="N") "Contact force along the ground normal: the law's (3.69), (3.49), (3.35); SCM's projected";
  Real force_horizontal(unit="N") "Contact force on the wheel along x";
  Real force_vertical(unit="N") "Contact force on the wheel along z";
  Real wheel_torque(unit="N.m") "Torque of the contact on the drive axis, against the drive (3.27)";

equation
  // Terrain under the wheel centre
  ground_slope = Terrain.slope(x, tan_alpha_0, tan_alpha_1 - tan_alpha_0, x_kink1, tan_alpha_2 - tan_alpha_1, x_kink2, w_kink);
  ground_height = Terrain.height(x, tan_alpha_0, tan_alpha_1 - tan_alpha_0, x_kink1, tan_alpha_2 - tan_alpha_1, x_kink2, w_kink);
  ground_angle = atan(ground_slope);
  cos_beta = 1/sqrt(1 + ground_slope*ground_slope);
  sin_beta = ground_slope*cos_beta;

  // Contact geometry and kinematics
  penetration = cos_beta*(ground_height - (z - r_wheel)); // (3.67)
  penetration_rate = cos_beta*(ground_slope*vx - vz); // (3.68)
  tangential_speed = vx*cos_beta + vz*sin_beta;
  slip_velocity = omega*r_wheel - tangential_speed; // (3.84), (3.50)

  // Contact: the law of contact_model (WheelContact), fed with the kinematics and the TerRA states
  wheel.d = 1.0*penetration;
  wheel.d_dot = 1.0*penetration_rate;
  wheel.v_cx = 1.0*tangential_speed;
  wheel.v_slip = 1.0*slip_velocity;
  wheel.omega = 1.0*omega;
  wheel.tan_incline = 1.0*ground_slope; // (3.54): the ground inclination in the driving direction
  wheel.d_nEff = 1.0*d_nEff;
  wheel.d_peak = 1.0*d_peak;
  wheel.j_m = 1.0*j_m;
  wheel.x_m = 1.0*x_m;
  wheel.s_res = 1.0*s_res;
  der(d_nEff) = 1.0*wheel.d_nEff_rate; // (3.58)
  der(d_peak) = 1.0*wheel.d_peak_rate; // (3.59)
  der(j_m) = 1.0*wheel.j_m_rate; // (3.61)
  der(x_m) = 1.0*wheel.x_m_rate; // (3.62)
  der(s_res) = 1.0*wheel.s_res_rate; // (3.65)

  // SCM soil port: the wheel body, and the soil's wrench (contact_model = 3)
  scm_centre[1, :] = {x, 0, z};
  scm_axis[1, :] = {0, 1, 0};
  scm_angle[1] = 1.0*wheel_angle;
  scm_velocity[1, :] = {vx, 0, vz};
  scm_omega[1, :] = {0, omega, 0}; // forward rolling turns about +y
  der(wheel_angle) = 1.0*omega;
  // Contact force and torque of the selected law: tangent (cos beta, sin beta), normal (-sin beta, cos beta)
  force_horizontal = noEvent(if contact_model == 3 then 1.0*scm_force[1, 1] else wheel.force_x*cos_beta - wheel.normal_force*sin_beta);
  force_vertical = noEvent(if contact_model == 3 then 1.0*scm_force[1, 3] else wheel.force_x*sin_beta + wheel.normal_force*cos_beta);
  force_tangent = noEvent(if contact_model == 3 then scm_force[1, 1]*cos_beta + scm_force[1, 3]*sin_beta else 1.0*wheel.force_x);
  force_normal = noEvent(if contact_model == 3 then scm_force[1, 3]*cos_beta - scm_force[1, 1]*sin_beta else 1.0*wheel.normal_force);
  wheel_torque = noEvent(if contact_model == 3 then -scm_torque[1, 2] else 1.0*wheel.contact_torque);
  // Carriage
  der(x) = vx;
  der(z) = vz;
  m_load*der(vx) = force_horizontal - F_resist;
  m_load*der(vz) = force_vertical - m_load*g;
  // Wheel
  I_drive*der(omega) = drive_torque - wheel_torque; // (3.27)

  // Drive: PI rate servo or torque input, then the actuator limit
  omega_error = omega_cmd - omega;
  der(xi) = 1.0*omega_error;
  T_selected = noEvent(if drive_mode == 1 then K_p*omega_error + K_i*xi else T_cmd);
  drive_torque = noEvent(min(max(T_selected, -T_max), T_max));

  // Outputs: copies "y = 1.0*local" (a plain alias "y = local" makes rumoca
  // 0.9.13 evaluate the local, and what it reads, before its inputs)
  z_ground = 1.0*ground_height;
  beta = 1.0*ground_angle;
  sinkage = 1.0*penetration;
  F_N = 1.0*force_normal;
  v_sl = 1.0*slip_velocity;
  F_x = 1.0*force_tangent;
  T_drive = 1.0*drive_torque;
  sinkage_eff = 1.0*wheel.effective_sinkage;
  sinkage_nEff = 1.0*wheel.slip_sinkage;

end SingleWheelRig;
