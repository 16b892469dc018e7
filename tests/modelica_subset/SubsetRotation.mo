model SubsetRotation
  "Inline 3x3 rotation matrix R = Rz(yaw)*Ry(pitch)*Rx(roll) of state angles, applied to body vectors: rWorld = R*rBody and der(pos) = R*vBody"
  parameter Real rates[3](each unit = "rad/s") = {0.3, 0.2, 0.5} "Roll, pitch and yaw rates";
  parameter Real rBody[3](each unit = "m") = {1.0, 2.0, 0.5} "A constant vector in body axes";
  parameter Real vBody[3](each unit = "m/s") = {1.0, 0.0, 0.2} "A constant velocity in body axes";
  Real angles[3](each unit = "rad", start = {0.1, 0.2, 0.3}, each fixed = true) "Roll, pitch, yaw";
  Real pos[3](each unit = "m", each start = 0.0, each fixed = true) "Integral of R*vBody";
  Real R[3, 3](each unit = "1") "Body-to-world rotation matrix";
  Real rWorld[3](each unit = "m") "rBody in world axes";
equation
  der(angles) = rates;
  R = {{cos(angles[3]), -sin(angles[3]), 0}, {sin(angles[3]), cos(angles[3]), 0}, {0, 0, 1}}
    *{{cos(angles[2]), 0, sin(angles[2])}, {0, 1, 0}, {-sin(angles[2]), 0, cos(angles[2])}}
    *{{1, 0, 0}, {0, cos(angles[1]), -sin(angles[1])}, {0, sin(angles[1]), cos(angles[1])}};
  rWorld = R*rBody;
  der(pos) = R*vBody;
end SubsetRotation;
