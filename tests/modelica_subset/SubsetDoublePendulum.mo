model SubsetDoublePendulum
  "Planar double pendulum of point masses on massless rods, in minimal coordinates (absolute angles): M(q)*der(qd) = h(q, qd), no damping, so energy is conserved"
  parameter Real m1(unit = "kg") = 1.0 "Mass of bob 1";
  parameter Real m2(unit = "kg") = 0.7 "Mass of bob 2";
  parameter Real l1(unit = "m") = 1.0 "Length of rod 1";
  parameter Real l2(unit = "m") = 0.8 "Length of rod 2";
  parameter Real g(unit = "m/s2") = 9.81 "Gravitational acceleration";
  parameter Real q1_start(unit = "rad") = 1.2 "Initial angle of rod 1";
  parameter Real q2_start(unit = "rad") = -0.4 "Initial angle of rod 2";
  Real q[2](each unit = "rad", start = {q1_start, q2_start}, each fixed = true)
    "Absolute rod angles from the downward vertical";
  Real qd[2](each unit = "rad/s", start = {0.0, 0.5}, each fixed = true) "Angular rates";
  Real M[2, 2] "Mass matrix M(q)";
  Real h[2] "Right-hand side: centrifugal and gravity torques";
  Real energy(unit = "J") "Kinetic plus potential energy";
equation
  der(q) = qd;
  M = {{(m1 + m2)*l1^2, m2*l1*l2*cos(q[1] - q[2])},
       {m2*l1*l2*cos(q[1] - q[2]), m2*l2^2}};
  h = {-m2*l1*l2*sin(q[1] - q[2])*qd[2]^2 - (m1 + m2)*g*l1*sin(q[1]),
       m2*l1*l2*sin(q[1] - q[2])*qd[1]^2 - m2*g*l2*sin(q[2])};
  M*der(qd) = h;
  energy = 0.5*(m1 + m2)*l1^2*qd[1]^2 + 0.5*m2*l2^2*qd[2]^2
    + m2*l1*l2*cos(q[1] - q[2])*qd[1]*qd[2]
    - (m1 + m2)*g*l1*cos(q[1]) - m2*g*l2*cos(q[2]);
end SubsetDoublePendulum;
