partial model SubsetLawParameters
  "Parameters shared by the law and the model that uses it (extends: the same declarations, once)"
  parameter SubsetUnits.TranslationalSpringConstant k = 100 "Stiffness";
  parameter SubsetUnits.TranslationalDampingConstant damping = 1 "Damping";
end SubsetLawParameters;

model SubsetContactLaw
  "One contact law of three, chosen by an Integer parameter: a component with parameters set by modifiers, inherited parameters, a derived binding, a function call and variables defined from outside"
  extends SubsetLawParameters;
  parameter Integer law(min = 0, max = 2) = 0 "Law: 0 = spring-damper, 1 = stiffened spring k_stiff*d + damping*d_dot, 2 = softSpring(d, scale)*k*scale";
  parameter SubsetUnits.Length scale = 0.1 "Deflection where the soft spring of law 2 turns linear";
  parameter SubsetUnits.TranslationalSpringConstant k_stiff = 1.5*k "Stiffness of law 1, derived from k";
  SubsetUnits.Length d "Deflection (its equation is in the model that uses the law)";
  SubsetUnits.Velocity d_dot "Deflection rate (its equation is in the model that uses the law)";
  SubsetUnits.Force F "Restoring force of the selected law";
equation
  F = noEvent(if law == 1 then k_stiff*d + damping*d_dot
    else if law == 2 then k*scale*SubsetFunctionLib.softSpring(d, scale) + damping*d_dot
    else k*d + damping*d_dot);
end SubsetContactLaw;

model SubsetComponents
  "Four masses on contact laws: a component array with per-element and each modifiers that pass top-level parameters down, one scalar component, and the parameters k, damping inherited with a modifier"
  extends SubsetLawParameters(damping = 0.5);
  parameter Integer law[3](each min = 0, each max = 2) = {0, 1, 2} "Law of each array element";
  parameter SubsetUnits.Mass m = 1 "Mass on each law";
  SubsetContactLaw contact[3](each k = k, each damping = damping, law = law) "Array of components";
  SubsetContactLaw single(k = 2*k, damping = damping, law = 1) "Scalar component";
  SubsetUnits.Length x[4](start = {0.1, 0.2, 0.3, -0.05}, each fixed = true) "Positions";
  SubsetUnits.Velocity v[4](each start = 0, each fixed = true) "Velocities";
  output SubsetUnits.Force F[4] "Restoring forces (copies)";
equation
  for i in 1:3 loop
    contact[i].d = 1.0*x[i];
    contact[i].d_dot = 1.0*v[i];
  end for;
  single.d = 1.0*x[4];
  single.d_dot = 1.0*v[4];
  for i in 1:3 loop
    F[i] = 1.0*contact[i].F;
  end for;
  F[4] = 1.0*single.F;
  der(x) = v;
  for i in 1:3 loop
    m*der(v[i]) = -contact[i].F;
  end for;
  m*der(v[4]) = -single.F;
end SubsetComponents;
