package SubsetFunctionLib
  "Scalar functions for the compiler subset tests: protected variables, if/elseif statements, a for loop, nested calls and the builtins the project's models use"

  function softSpring
    "C1 soft spring of s = u/scale: 0.5*s*abs(s) for abs(s) <= 1, s - 0.5 above, s + 0.5 below (if/elseif statements, a protected variable)"
    input Real u(unit = "m") "Deflection";
    input Real scale(unit = "m") "Deflection where the spring turns linear";
    output Real force(unit = "1") "Normalised spring force";
  protected
    Real s(unit = "1") "Normalised deflection";
  algorithm
    s := u/scale;
    if s > 1 then
      force := s - 0.5;
    elseif s < -1 then
      force := s + 0.5;
    else
      force := 0.5*s*abs(s);
    end if;
  end softSpring;

  function logCosh
    "log(cosh(u)) without overflow: abs(u) + log(1 + exp(-2*abs(u))) - log(2)"
    input Real u(unit = "1") "Argument";
    output Real value(unit = "1") "log(cosh(u))";
  algorithm
    value := abs(u) + log(1 + exp(-2*abs(u))) - log(2);
  end logCosh;

  function smoothRamp
    "max(0, s) rounded over the length w: (s + w*logCosh(s/w) + w*log(2))/2 (a nested function call)"
    input Real s(unit = "m") "Distance past the corner";
    input Real w(unit = "m") "Rounding length";
    output Real ramp(unit = "m") "Rounded ramp";
  algorithm
    ramp := 0.5*(s + w*logCosh(s/w) + w*log(2));
  end smoothRamp;

  function smoothMix
    "A smooth sum of builtins: tanh, sqrt, atan2, exp, log, tan, atan (a protected variable)"
    input Real x(unit = "1") "First argument";
    input Real v(unit = "1") "Second argument";
    output Real value(unit = "1") "The sum";
  protected
    Real r2(unit = "1") "1 + x^2";
  algorithm
    r2 := 1 + x^2;
    value := tanh(2*x) + sqrt(r2) + atan2(v, r2) + exp(-x^2) + log(r2) + tan(0.3*x) + atan(v);
  end smoothMix;

  function powerSum
    "x + x^2 + ... + x^n by a for loop whose index is not used in the body (an index in an expression does not compile)"
    input Real x(unit = "1") "Base";
    input Integer n "Number of terms";
    output Real total(unit = "1") "The sum of the powers";
  protected
    Real term(unit = "1") "Current power of x";
  algorithm
    total := 0;
    term := 1;
    for i in 1:n loop
      term := term*x;
      total := total + term;
    end for;
  end powerSum;

  function clamp
    "u limited to [-limit, limit] with noEvent(min(max(...)))"
    input Real u(unit = "1") "Value";
    input Real limit(unit = "1") "Positive limit";
    output Real y(unit = "1") "Limited value";
  algorithm
    y := noEvent(min(max(u, -limit), limit));
  end clamp;

  function branch
    "C1 function with an if-expression: x - 0.25 for x > 0.5, else x^2"
    input Real x(unit = "1") "Argument";
    output Real y(unit = "1") "Value";
  algorithm
    y := noEvent(if x > 0.5 then x - 0.25 else x^2);
  end branch;

  function branchStatement
    "The function branch written with an if-statement"
    input Real x(unit = "1") "Argument";
    output Real y(unit = "1") "Value";
  algorithm
    if x > 0.5 then
      y := x - 0.25;
    else
      y := x^2;
    end if;
  end branchStatement;

end SubsetFunctionLib;
