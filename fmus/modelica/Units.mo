package Units
  "SI type aliases as the Modelica Standard Library writes them (Modelica.Units.SI): quantity and unit declared once, final"
  type Length = Real(final quantity = "Length", final unit = "m") "Length";
  type Velocity = Real(final quantity = "Velocity", final unit = "m/s") "Velocity";
  type AngularVelocity = Real(final quantity = "AngularVelocity", final unit = "rad/s") "Angular velocity";
  type Angle = Real(final quantity = "Angle", final unit = "rad") "Angle";
  type Acceleration = Real(final quantity = "Acceleration", final unit = "m/s2") "Acceleration";
  type Time = Real(final quantity = "Time", final unit = "s") "Time";
  type Force = Real(final quantity = "Force", final unit = "N") "Force";
  type Torque = Real(final quantity = "Torque", final unit = "N.m") "Torque";
  type Pressure = Real(final quantity = "Pressure", final unit = "Pa") "Pressure";
  type Mass = Real(final quantity = "Mass", final unit = "kg") "Mass";
  type Density = Real(final quantity = "Density", final unit = "kg/m3") "Density";
  type TranslationalSpringConstant = Real(final quantity = "TranslationalSpringConstant", final unit = "N/m") "Translational spring constant";
  type TranslationalDampingConstant = Real(final quantity = "TranslationalDampingConstant", final unit = "N.s/m") "Translational damping constant";
  type Energy = Real(final quantity = "Energy", final unit = "N.m") "Energy (a force integrated over a path)";
  type InverseVelocity = Real(final quantity = "InverseVelocity", final unit = "s/m") "Inverse velocity: the gain of a velocity in a dimensionless function";
  type RateConstant = Real(final quantity = "RateConstant", final unit = "1/s") "Rate constant";
  type Ratio = Real(final quantity = "Ratio", final unit = "1") "Dimensionless ratio";
end Units;
