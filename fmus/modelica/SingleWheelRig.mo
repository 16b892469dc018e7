model SingleWheelRig
  "Single-wheel test rig: one rigid wheel carrying a carriage that is free in x and z, on a 2-D kinked terrain, synthesis contact model (dissertation Sec. 3.7)"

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

  // Terrain
  parameter Real alpha_0(unit="rad") = 0 "Slope angle before kink 1";
  parameter Real alpha_1(unit="rad") = 0 "Slope angle between kink 1 and kink 2";
  parameter Real alpha_2(unit="rad") = 0 "Slope angle after kink 2";
  parameter Real x_kink1(unit="m") = 1e3 "Position of kink 1";
  parameter Real x_kink2(unit="m") = 2e3 "Position of kink 2";
  parameter Real w_kink(unit="m") = 0.02 "Transition length of each rounded kink";

  // Drive
  parameter Integer drive_mode = 0 "Drive mode: 0 = torque input T_cmd, 1 = PI rate servo on omega_cmd";
  parameter Real K_p(unit="N.m.s/rad") = 200 "Servo proportional gain";
  parameter Real K_i(unit="N.m/rad") = 400 "Servo integral gain (no anti-windup)";
  parameter Real T_max(unit="N.m") = 30 "Drive actuator torque limit";

  // Initial state: at rest in static equilibrium on the ground
  parameter Real x_start(unit="m") = 0 "Initial horizontal wheel centre position";
  parameter Real vx_start(unit="m/s") = 0 "Initial horizontal velocity";
  parameter Real omega_start(unit="rad/s") = 0 "Initial wheel rate";
  parameter Real z_start(unit="m") = Terrain.height(x_start, alpha_0, alpha_1, alpha_2, x_kink1, x_kink2, w_kink) + r_wheel - m_load*g/k_s
    "Initial wheel centre height: vertical penetration m_load*g/k_s below the rim-on-ground height (exact on flat ground)";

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

  Real xi(unit="rad", start=0, fixed=true) "Servo integrator state, integral of omega_cmd - omega";

  // Local variables: the dynamics read only these. Each output above is an alias
  // of one of them (rumoca 0.9.13 evaluates outputs before locals and may freeze
  // the if-branch of a function call that defines an output; see fmus/modelica/README.md).
  Real ground_slope(unit="1") "Ground slope dz_g/dx under the wheel";
  Real ground_height(unit="m") "Terrain height z_g under the wheel centre";
  Real ground_angle(unit="rad") "Ground slope angle beta";
  Real penetration(unit="m") "Sinkage d along the ground normal (3.67)";
  Real penetration_rate(unit="m/s") "Sinkage rate d_dot (3.68)";
  Real normal_force(unit="N") "Normal contact force (3.69)";
  Real tangential_speed(unit="m/s") "Contact point velocity v_t along the ground tangent";
  Real slip_velocity(unit="m/s") "Slip velocity omega*r - v_t (3.84)";
  Real longitudinal_force(unit="N") "Longitudinal contact force along the ground tangent (3.85)";
  Real omega_error(unit="rad/s") "Wheel rate error omega_cmd - omega";
  Real T_selected(unit="N.m") "Drive torque before the actuator limit";
  Real drive_torque(unit="N.m") "Actual (limited) drive torque";

equation
  // Terrain under the contact point (x, z - r_wheel)
  ground_slope = Terrain.slope(x, alpha_0, alpha_1, alpha_2, x_kink1, x_kink2, w_kink);
  ground_height = Terrain.height(x, alpha_0, alpha_1, alpha_2, x_kink1, x_kink2, w_kink);
  ground_angle = atan(ground_slope);

  // Contact
  penetration = cos(ground_angle)*(ground_height - (z - r_wheel)); // (3.67)
  penetration_rate = cos(ground_angle)*(ground_slope*vx - vz); // (3.68)
  normal_force = WheelGroundContact.normalForce(penetration, penetration_rate, k_s, k_d); // (3.69)
  tangential_speed = vx*cos(ground_angle) + vz*sin(ground_angle);
  slip_velocity = omega*r_wheel - tangential_speed; // (3.84)
  longitudinal_force = WheelGroundContact.longitudinalForce(normal_force, slip_velocity, phi_SS, k_vx); // (3.85)

  // Carriage: tangent (cos beta, sin beta), normal (-sin beta, cos beta)
  der(x) = vx;
  der(z) = vz;
  m_load*der(vx) = longitudinal_force*cos(ground_angle) - normal_force*sin(ground_angle) - F_resist;
  m_load*der(vz) = longitudinal_force*sin(ground_angle) + normal_force*cos(ground_angle) - m_load*g;

  // Wheel
  I_drive*der(omega) = drive_torque - r_wheel*longitudinal_force; // (3.27)

  // Drive: PI rate servo or torque input, then the actuator limit
  omega_error = omega_cmd - omega;
  der(xi) = omega_error;
  T_selected = noEvent(if drive_mode == 1 then K_p*omega_error + K_i*xi else T_cmd);
  drive_torque = noEvent(min(max(T_selected, -T_max), T_max));

  // Outputs
  z_ground = ground_height;
  beta = ground_angle;
  sinkage = penetration;
  F_N = normal_force;
  v_sl = slip_velocity;
  F_x = longitudinal_force;
  T_drive = drive_torque;

end SingleWheelRig;
