model WrongIfEquation
  "An if-equation that defines an algebraic variable: rumoca 0.9.13 compiles it, but the variable stays 0 (silently wrong)"
  parameter Real slow(unit = "1") = 0.2 "Rate factor below the switch";
  Real x(unit = "1", start = 1, fixed = true) "State";
  Real a(unit = "1/s") "x above 0.5, slow*x below";
equation
  if x > 0.5 then
    a = x;
  else
    a = slow*x;
  end if;
  der(x) = -a;
end WrongIfEquation;
