package WheelGroundContact
  "Synthesis contact model of one wheel (dissertation Sec. 3.7): spring-damper normal force, slip-velocity tangential force"

  function normalForce
    "Spring-damper normal force without adhesion: F_N = max(0, k_s*d + k_d*d_dot) for d > 0, else 0 (3.69)"
    input Real sinkage(unit="m") "Sinkage d along the ground normal (3.67)";
    input Real sinkage_rate(unit="m/s") "Sinkage rate d_dot (3.68)";
    input Real k_s(unit="N/m") "Normal contact stiffness";
    input Real k_d(unit="N.s/m") "Normal contact damping";
    output Real F_N(unit="N") "Normal force, pushing the wheel out of the ground";
  algorithm
    F_N := noEvent(if sinkage > 0 then max(0, k_s*sinkage + k_d*sinkage_rate) else 0); // (3.69)
  end normalForce;

  function longitudinalForce
    "Longitudinal force F_x = F_N*tan(phi)*tanh(k_vx*v_sl) (3.85)"
    input Real F_N(unit="N") "Normal force";
    input Real v_sl(unit="m/s") "Slip velocity omega*r - v_t (3.84)";
    input Real phi(unit="rad") "Friction angle (sand-sand for grousered wheels)";
    input Real k_vx(unit="s/m") "Slip-velocity scaling of the tanh";
    output Real F_x(unit="N") "Longitudinal force along the ground tangent";
  algorithm
    F_x := F_N*tan(phi)*tanh(k_vx*v_sl); // (3.85)
  end longitudinalForce;

end WheelGroundContact;
