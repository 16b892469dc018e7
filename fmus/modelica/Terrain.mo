package Terrain
  "2-D ground height profile z_g(x) with up to two rounded slope kinks (x forward, z up)"

  function smoothStep
    "Smooth unit step sigma(u) = (1 + tanh(u))/2, from 0 (u << 0) to 1 (u >> 0)"
    input Real u(unit="1") "Normalised coordinate";
    output Real sigma(unit="1") "Step value in (0, 1)";
  algorithm
    sigma := 0.5*(1 + tanh(u));
  end smoothStep;

  function logCosh
    "log(cosh(u)) without overflow: |u| + log(1 + exp(-2|u|)) - log(2)"
    input Real u(unit="1") "Argument";
    output Real value(unit="1") "log(cosh(u))";
  algorithm
    value := abs(u) + log(1 + exp(-2*abs(u))) - log(2);
  end logCosh;

  function smoothRamp
    "Antiderivative L(s) of smoothStep(s/w) with L(-inf) = 0: a ramp max(0, s) rounded over w"
    input Real s(unit="m") "Distance past the kink";
    input Real w_kink(unit="m") "Transition length of the rounding";
    output Real ramp(unit="m") "L(s) = (s + w*logCosh(s/w) + w*log(2))/2";
  algorithm
    ramp := 0.5*(s + w_kink*logCosh(s/w_kink) + w_kink*log(2));
  end smoothRamp;

  function slope
    "Ground slope dz_g/dx = tan(a0) + (tan(a1) - tan(a0))*sigma((x - xk1)/w) + (tan(a2) - tan(a1))*sigma((x - xk2)/w)"
    input Real x(unit="m") "Horizontal position";
    input Real alpha_0(unit="rad") "Slope angle before kink 1";
    input Real alpha_1(unit="rad") "Slope angle between kink 1 and kink 2";
    input Real alpha_2(unit="rad") "Slope angle after kink 2";
    input Real x_kink1(unit="m") "Position of kink 1";
    input Real x_kink2(unit="m") "Position of kink 2";
    input Real w_kink(unit="m") "Transition length of each kink";
    output Real ground_slope(unit="1") "Slope dz_g/dx at x";
  algorithm
    ground_slope := tan(alpha_0)
      + (tan(alpha_1) - tan(alpha_0))*smoothStep((x - x_kink1)/w_kink)
      + (tan(alpha_2) - tan(alpha_1))*smoothStep((x - x_kink2)/w_kink);
  end slope;

  function height
    "Ground height z_g(x) = tan(a0)*x + (tan(a1) - tan(a0))*L(x - xk1) + (tan(a2) - tan(a1))*L(x - xk2)"
    input Real x(unit="m") "Horizontal position";
    input Real alpha_0(unit="rad") "Slope angle before kink 1";
    input Real alpha_1(unit="rad") "Slope angle between kink 1 and kink 2";
    input Real alpha_2(unit="rad") "Slope angle after kink 2";
    input Real x_kink1(unit="m") "Position of kink 1";
    input Real x_kink2(unit="m") "Position of kink 2";
    input Real w_kink(unit="m") "Transition length of each kink";
    output Real z_ground(unit="m") "Ground height at x";
  algorithm
    z_ground := tan(alpha_0)*x
      + (tan(alpha_1) - tan(alpha_0))*smoothRamp(x - x_kink1, w_kink)
      + (tan(alpha_2) - tan(alpha_1))*smoothRamp(x - x_kink2, w_kink);
  end height;

  function seededUniform
    "Deterministic pseudo-random number in [0, 1) from a seed and an index: frac(43758.5453*sin(12.9898*seed + 78.233*index)); the seeds of the terrain unevenness"
    input Real random_seed(unit="1") "Seed (an integer value)";
    input Real random_index(unit="1") "Index of the number drawn (an integer value)";
    output Real uniform(unit="1") "Number in [0, 1)";
  protected
    Real scaled(unit="1") "43758.5453*sin(12.9898*seed + 78.233*index)";
  algorithm
    scaled := 43758.5453*sin(12.9898*random_seed + 78.233*random_index);
    uniform := scaled - floor(scaled);
  end seededUniform;

end Terrain;
