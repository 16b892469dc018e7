package SubsetUnits
  "SI type aliases as the Modelica Standard Library writes them (Modelica.Units.SI)"
  type Length = Real(final quantity = "Length", final unit = "m") "Length";
  type Velocity = Real(final quantity = "Velocity", final unit = "m/s") "Velocity";
  type Force = Real(final quantity = "Force", final unit = "N") "Force";
  type Mass = Real(final quantity = "Mass", final unit = "kg") "Mass";
  type TranslationalSpringConstant = Real(final quantity = "TranslationalSpringConstant", final unit = "N/m") "Spring constant";
  type TranslationalDampingConstant = Real(final quantity = "TranslationalDampingConstant", final unit = "N.s/m") "Damping constant";
end SubsetUnits;
