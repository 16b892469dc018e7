package RoverActuators
  "Drive and steering actuators of the ExoMars BB2 wheel units: rate-dependent torque limit of Table 5.3"

  function upperTorqueLimit
    "Largest torque at axis rate w: T_max*min(1, max(0, 1 - w/w_max)) (written with if-expressions: rumoca calls libm for min/max). Driving in +w the limit falls linearly from T_max at rest to 0 at +w_max (Table 5.3); braking a -w motion T_max is available"
    input Real axis_rate(unit="rad/s") "Rate of the actuated axis";
    input Real torque_max(unit="N.m") "Maximum (stall) torque of the actuator";
    input Real rate_max(unit="rad/s") "Maximum rate of the actuator, where the driving torque reaches 0";
    output Real torque_upper(unit="N.m") "Upper torque limit, >= 0";
  algorithm
    torque_upper := noEvent(if axis_rate <= 0 then torque_max elseif axis_rate >= rate_max then 0
      else torque_max*(1 - axis_rate/rate_max));
  end upperTorqueLimit;

  function lowerTorqueLimit
    "Most negative torque at axis rate w: -T_max*min(1, max(0, 1 + w/w_max)), the mirror image of upperTorqueLimit"
    input Real axis_rate(unit="rad/s") "Rate of the actuated axis";
    input Real torque_max(unit="N.m") "Maximum (stall) torque of the actuator";
    input Real rate_max(unit="rad/s") "Maximum rate of the actuator, where the driving torque reaches 0";
    output Real torque_lower(unit="N.m") "Lower torque limit, <= 0";
  algorithm
    torque_lower := noEvent(if axis_rate >= 0 then -torque_max elseif axis_rate <= -rate_max then 0
      else -torque_max*(1 + axis_rate/rate_max));
  end lowerTorqueLimit;

  function limitedTorque
    "Actual actuator torque: the wanted torque clipped to [lowerTorqueLimit, upperTorqueLimit] at the current axis rate (Table 5.3)"
    input Real torque_wanted(unit="N.m") "Torque command (or servo output) before the limit";
    input Real axis_rate(unit="rad/s") "Rate of the actuated axis";
    input Real torque_max(unit="N.m") "Maximum (stall) torque of the actuator";
    input Real rate_max(unit="rad/s") "Maximum rate of the actuator";
    output Real torque_actual(unit="N.m") "Torque the actuator delivers";
  protected
    Real torque_upper_now(unit="N.m") "Upper limit at this rate";
    Real torque_lower_now(unit="N.m") "Lower limit at this rate";
  algorithm
    torque_upper_now := upperTorqueLimit(axis_rate, torque_max, rate_max);
    torque_lower_now := lowerTorqueLimit(axis_rate, torque_max, rate_max);
    torque_actual := noEvent(if torque_wanted > torque_upper_now then torque_upper_now
      elseif torque_wanted < torque_lower_now then torque_lower_now else torque_wanted);
  end limitedTorque;

end RoverActuators;
