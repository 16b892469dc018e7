package Terrain
  "Ground profile z_g(x) with up to two rounded slope kinks (x forward, z up), used by SingleWheelRig and RoverPlant, and the seeds of the rover's unevenness"

  /* z_g(x) = tan_0*x + jump_1*L(x - x_1) + jump_2*L(x - x_2), where jump_k is
     the change of the slope tangent at kink k and L(s) the antiderivative of
     the smooth step sigma(s/w) = (1 + tanh(s/w))/2 with L(-inf) = 0, a ramp
     max(0, s) rounded over w: L(s) = (s + w*log(cosh(s/w)) + w*log(2))/2.
     Both are written with the one exponential e = exp(-2|s|/w):
     L(s) = (s + |s| + w*log(1 + e))/2, sigma = 1/(1 + e) for s >= 0 and
     e/(1 + e) below (no overflow, one libm call each); beyond 20 transition
     lengths e < 5e-18 is 0 to double precision and is not evaluated. A kink
     with jump_k = 0 is not evaluated. */

  /* Function inputs and outputs are named unlike the variables of the models
     that call them (a rumoca 0.9.13 rule, README "Modelling rules"). */

  function kinkDecay
    "e = exp(-2|s|/w) within 20 transition lengths of the kink, else 0"
    input Units.Length dist "Distance s past the kink";
    input Units.Length wk "Transition length w of the rounding";
    output Units.Ratio decay "exp(-2|s|/w), 0 beyond 20 w";
  algorithm
    decay := noEvent(if abs(dist) < 20*wk then exp(-2*abs(dist)/wk) else 0);
  end kinkDecay;

  function kinkRamp
    "Rounded ramp L(s) = (s + |s| + w*log(1 + e))/2: max(0, s) rounded over w"
    input Units.Length dist "Distance s past the kink";
    input Units.Length wk "Transition length w of the rounding";
    output Units.Length ramp "L(s)";
  protected
    Units.Ratio decay "exp(-2|s|/w)";
  algorithm
    decay := kinkDecay(dist, wk);
    ramp := 0.5*(dist + abs(dist) + noEvent(if decay > 0 then wk*log(1 + decay) else 0));
  end kinkRamp;

  function kinkStep
    "Smooth unit step sigma(s/w) = (1 + tanh(s/w))/2 = 1/(1 + e) for s >= 0, e/(1 + e) below"
    input Units.Length dist "Distance s past the kink";
    input Units.Length wk "Transition length w of the rounding";
    output Units.Ratio step "sigma(s/w), in (0, 1)";
  protected
    Units.Ratio decay "exp(-2|s|/w)";
  algorithm
    decay := kinkDecay(dist, wk);
    step := noEvent(if dist >= 0 then 1/(1 + decay) else decay/(1 + decay));
  end kinkStep;

  function height
    "Ground height z_g(x) = tan_0*x + jump_1*L(x - x_1) + jump_2*L(x - x_2)"
    input Units.Length xp "Horizontal position x";
    input Units.Ratio t0 "Slope tangent tan_0 before kink 1";
    input Units.Ratio j1 "Change jump_1 of the slope tangent at kink 1";
    input Units.Length xk1 "Position x_1 of kink 1";
    input Units.Ratio j2 "Change jump_2 of the slope tangent at kink 2";
    input Units.Length xk2 "Position x_2 of kink 2";
    input Units.Length wk "Transition length w of each kink";
    output Units.Length zg "Ground height at x";
  algorithm
    zg := t0*xp
      + noEvent(if abs(j1) > 0 then j1*kinkRamp(xp - xk1, wk) else 0)
      + noEvent(if abs(j2) > 0 then j2*kinkRamp(xp - xk2, wk) else 0);
  end height;

  function slope
    "Ground slope dz_g/dx = tan_0 + jump_1*sigma((x - x_1)/w) + jump_2*sigma((x - x_2)/w)"
    input Units.Length xp "Horizontal position x";
    input Units.Ratio t0 "Slope tangent tan_0 before kink 1";
    input Units.Ratio j1 "Change jump_1 of the slope tangent at kink 1";
    input Units.Length xk1 "Position x_1 of kink 1";
    input Units.Ratio j2 "Change jump_2 of the slope tangent at kink 2";
    input Units.Length xk2 "Position x_2 of kink 2";
    input Units.Length wk "Transition length w of each kink";
    output Units.Ratio dzdx "Slope dz_g/dx at x";
  algorithm
    dzdx := t0
      + noEvent(if abs(j1) > 0 then j1*kinkStep(xp - xk1, wk) else 0)
      + noEvent(if abs(j2) > 0 then j2*kinkStep(xp - xk2, wk) else 0);
  end slope;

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
