model LoudModelicaReference
  "Refers to the Modelica Standard Library, which rumoca does not have here"
  Real x(unit = "1", start = 0.5, fixed = true) "State";
equation
  der(x) = -Modelica.Constants.pi*x;
end LoudModelicaReference;
