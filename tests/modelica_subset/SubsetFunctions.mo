model SubsetFunctions
  "Oscillator whose forces come from scalar functions of SubsetFunctionLib, each called into a local algebraic variable; a parameter binding that calls a function; and algebraic-only uses of abs, min, max, noEvent and smooth"
  parameter Real scale(unit = "m") = 0.4 "Deflection where the soft spring turns linear";
  parameter Real w(unit = "m") = 0.3 "Rounding length of the ramp";
  parameter Real limit(unit = "1") = 0.6 "Limit of the clamped term";
  parameter Integer n_terms = 3 "Number of terms of the power sum";
  parameter Real x_start(unit = "m") = 1.0 "Initial position";
  parameter Real v_start(unit = "m/s") = SubsetFunctionLib.smoothRamp(x_start - 0.8, w)
    "Initial velocity, a function call in a parameter binding";
  Real x(unit = "m", start = x_start, fixed = true) "Position";
  Real v(unit = "m/s", start = v_start, fixed = true) "Velocity";
  Real spring(unit = "1") "softSpring(x, scale)";
  Real mixed(unit = "1") "smoothMix(x, v)";
  Real ramp(unit = "m") "smoothRamp(x, w)";
  Real powers(unit = "1") "powerSum(x, n_terms), plain variables as arguments (an expression argument crashes rumoca)";
  Real clamped(unit = "1") "clamp(3*x, limit), read by no derivative";
  Real kinked(unit = "1") "abs, min, max and smooth outside functions, read by no derivative";
equation
  spring = SubsetFunctionLib.softSpring(x, scale);
  mixed = SubsetFunctionLib.smoothMix(x, v);
  ramp = SubsetFunctionLib.smoothRamp(x, w);
  powers = SubsetFunctionLib.powerSum(x, n_terms);
  clamped = SubsetFunctionLib.clamp(3*x, limit);
  kinked = abs(v) + min(x, 0.2) + max(v, -0.1) + smooth(1, noEvent(if x > 0 then x^2 else 0));
  der(x) = v;
  der(v) = -spring - 0.2*v + 0.05*mixed - 0.3*ramp + 0.05*powers;
end SubsetFunctions;
