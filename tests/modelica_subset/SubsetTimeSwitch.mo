model SubsetTimeSwitch
  "Rotors whose axis torque a per-rotor Integer code array switches at a per-rotor time (noEvent if-elseif-expressions on a clock state, the construct of RoverPlant's actuator faults): 0 the command, 1 none, 2 a spring-damper lock on a continuous state integrated from the switch time on, 3 scaled; the lock's set point of code 4 moves at a saturated rate"
  parameter Integer code[4](each min = 0, each max = 4) = {1, 2, 3, 4} "Fault code per rotor (0: the command throughout)";
  parameter Real t_on[4](each unit = "s", each min = 0) = {0.3, 0.3, 0.3, 0.3} "Switch time per rotor";
  parameter Real factor[4](each unit = "1") = {0.5, 0.5, 0.5, 0.5} "Code 3: ratio of the axis torque to the command";
  parameter Real target[4](each unit = "rad") = {0.2, 0.2, 0.2, 0.2} "Code 4: angle the lock's set point moves to";
  parameter Real torque_cmd(unit = "N.m") = 1.0 "Torque command";
  parameter Real inertia(unit = "kg.m2") = 1.0 "Rotor inertia";
  parameter Real stiffness(unit = "N.m/rad") = 400 "Lock stiffness";
  parameter Real damping(unit = "N.m.s/rad") = 40 "Lock damping";
  parameter Real rate_max(unit = "rad/s") = 0.5 "Code 4: largest rate of the lock's set point";
  parameter Real tau_set(unit = "s") = 0.02 "Code 4: time constant of the set point's final approach";
  Real fault_clock(unit = "s", start = 0, fixed = true) "The model's time as a state (time itself breaks rumoca's C template in an algebraic equation: loud_failure/LoudTimeInAlgebraic.mo)";
  Real phi[4](each unit = "rad", each start = 0, each fixed = true) "Rotor angle";
  Real omega[4](each unit = "rad/s", each start = 0, each fixed = true) "Rotor rate";
  Real lock[4](each unit = "rad", each start = 0, each fixed = true) "Code 2: rotation since the switch time";
  Real set_point[4](each unit = "rad", each start = 0, each fixed = true) "Code 4: the lock's set point (follows phi before the switch)";
  Real set_rate[4](each unit = "rad/s") "Rate of the set point";
  output Real torque_axis[4](each unit = "N.m") "Torque reaching the axis";
equation
  der(fault_clock) = 1;
  for i in 1:4 loop
    der(lock[i]) = noEvent(if code[i] == 2 and fault_clock >= t_on[i] then omega[i] else 0);
    set_rate[i] = noEvent(if code[i] == 4 and fault_clock >= t_on[i] then
      (if target[i] - set_point[i] > rate_max*tau_set then rate_max
       elseif target[i] - set_point[i] < -rate_max*tau_set then -rate_max
       else (target[i] - set_point[i])/tau_set)
      else omega[i]);
    der(set_point[i]) = 1.0*set_rate[i];
    torque_axis[i] = noEvent(if code[i] == 0 or fault_clock < t_on[i] then torque_cmd
      elseif code[i] == 1 then 0
      elseif code[i] == 2 then torque_cmd - stiffness*lock[i] - damping*omega[i]
      elseif code[i] == 3 then factor[i]*torque_cmd
      else torque_cmd - stiffness*(phi[i] - set_point[i]) - damping*(omega[i] - set_rate[i]));
    der(phi[i]) = omega[i];
    inertia*der(omega[i]) = torque_axis[i];
  end for;
end SubsetTimeSwitch;
