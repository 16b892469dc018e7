model SubsetModes
  "Rotor driven by a torque selected by an Integer mode parameter (noEvent if-expression), limited by noEvent(min(max(...))), against a one-sided spring written as an inline noEvent if-expression in an output equation"
  parameter Integer mode = 0 "Drive mode: 0 = constant torque torque_cmd, 1 = proportional rate servo on omega_target";
  parameter Real torque_cmd(unit = "N.m") = 0.5 "Torque command of mode 0";
  parameter Real gain(unit = "N.m.s/rad") = 2.0 "Servo gain of mode 1";
  parameter Real omega_target(unit = "rad/s") = 1.0 "Rate target of mode 1";
  parameter Real torque_max(unit = "N.m") = 0.8 "Actuator torque limit";
  parameter Real inertia(unit = "kg.m2") = 1.0 "Rotor inertia";
  parameter Real friction(unit = "N.m.s/rad") = 0.1 "Viscous friction";
  parameter Real stiffness(unit = "N.m/rad") = 3.0 "Stiffness of the one-sided spring";
  parameter Real phi_contact(unit = "rad") = 0.3 "Angle where the one-sided spring engages";
  Real phi(unit = "rad", start = 0, fixed = true) "Rotor angle";
  Real omega(unit = "rad/s", start = 0, fixed = true) "Rotor rate";
  Real selected(unit = "N.m") "Drive torque of the selected mode, before the limit";
  output Real torque(unit = "N.m") "Limited drive torque";
  output Real spring_torque(unit = "N.m") "One-sided spring torque, zero below phi_contact";
equation
  selected = noEvent(if mode == 1 then gain*(omega_target - omega) else torque_cmd);
  torque = noEvent(min(max(selected, -torque_max), torque_max));
  spring_torque = noEvent(if phi > phi_contact then stiffness*(phi - phi_contact) else 0);
  der(phi) = omega;
  inertia*der(omega) = torque - spring_torque - friction*omega;
end SubsetModes;
