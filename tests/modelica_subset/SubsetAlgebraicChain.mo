model SubsetAlgebraicChain
  "Chained algebraic variables declared and written in reverse order of evaluation, s1(s2(s3(v))), feeding an implicit mass*der(v) = -s1"
  parameter Real mass(unit = "kg") = 1.5 "Mass of the implicit equation";
  parameter Real weight(unit = "1") = 0.5 "Weight of s2 in s1";
  Real x(unit = "m", start = 1.0, fixed = true) "Position";
  Real v(unit = "m/s", start = 0.0, fixed = true) "Velocity";
  Real s1(unit = "N") "Force weight*s2 + x";
  Real s2(unit = "1") "s3^2";
  Real s3(unit = "1") "sin(v)";
equation
  der(x) = v;
  mass*der(v) = -s1;
  s1 = weight*s2 + x;
  s2 = s3^2;
  s3 = sin(v);
end SubsetAlgebraicChain;
