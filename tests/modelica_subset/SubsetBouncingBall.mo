model SubsetBouncingBall
  "Ball bouncing on the ground h = 0: when h < 0, reinit(v, -restitution*pre(v)); the detection time and the bounce count are recorded"
  parameter Real g(unit = "m/s2") = 9.81 "Gravitational acceleration";
  parameter Real restitution(unit = "1") = 0.8 "Coefficient of restitution";
  parameter Real h_start(unit = "m") = 1.0 "Drop height";
  Real h(unit = "m", start = h_start, fixed = true) "Height";
  Real v(unit = "m/s", start = 0, fixed = true) "Vertical velocity";
  discrete Real t_bounce(unit = "s", start = 0, fixed = true) "Time at which the last bounce was handled";
  Integer n_bounce(start = 0, fixed = true) "Number of bounces";
equation
  der(h) = v;
  der(v) = -g;
  when h < 0 then
    reinit(v, -restitution*pre(v));
    t_bounce = time;
    n_bounce = pre(n_bounce) + 1;
  end when;
end SubsetBouncingBall;
