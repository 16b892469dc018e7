package TerRA
  "TerRA, Terramechanics for Real-time Application (dissertation Sec. 3.6, (3.41)-(3.66)): the algebraic parts of the model; its five states live in the model that uses it"

  /* Sinkages (Figure 3.5): the geometric sinkage d splits into the effective
     sinkage d_eff (elastic and plastic compaction, carries the normal force) and
     the non-effective slip-sinkage d_nEff (soil shovelled to the back), (3.41).
     States of the user: d_nEff (3.58), the peak sinkage d_peak (3.43), (3.59),
     the shear length j_m (3.61), the shear point x_m (3.62) and the integrator
     of the resistance PI law (3.65). The functions below take and return
     scalars (rumoca 0.9.13); their input names differ from the variable names
     of the models that call them. */

  function peakForce
    "Peak normal force F_peak = k_s*d_peak^k_exp (3.44), 0 for d_peak <= 0"
    input Real d_p(unit="m") "Peak sinkage";
    input Real ks "Virgin-curve coefficient k_s [N/m^k_exp]";
    input Real kexp(unit="1") "Virgin-curve exponent k_exp";
    output Real force(unit="N") "Peak force";
  algorithm
    force := noEvent(if d_p > 0 then ks*d_p^kexp else 0); // (3.44)
  end peakForce;

  function slipSinkageRate
    "Slip-sinkage rate k_sls*|v_sl| with k_sls = k_sls,max*(max(k_sls,0 - d, 0)/k_sls,0)^k_sls,exp (3.51)"
    input Real d_t(unit="m") "Total sinkage d";
    input Real slip_speed(unit="m/s") "Slip velocity v_sl (3.50)";
    input Real ksls_max(unit="1") "Maximum coefficient k_sls,max";
    input Real ksls_0(unit="m") "Total sinkage k_sls,0 at which slip-sinkage stops";
    input Real ksls_exp(unit="1") "Exponent k_sls,exp";
    output Real rate(unit="m/s") "Slip-sinkage rate";
  algorithm
    rate := ksls_max*abs(slip_speed)*noEvent(if ksls_exp == 1 then max(ksls_0 - d_t, 0)/ksls_0
      else (max(ksls_0 - d_t, 0)/ksls_0)^ksls_exp); // (3.51)
  end slipSinkageRate;

  function contactLength
    "Contact patch length l = 2*sqrt(2*r*d - d^2) (3.55), d limited to [0, r]"
    input Real d_t(unit="m") "Total sinkage";
    input Real rad(unit="m") "Wheel radius";
    output Real len(unit="m") "Contact length";
  protected
    Real depth(unit="m") "Sinkage limited to [0, r]";
  algorithm
    depth := min(max(d_t, 0), rad);
    len := 2*sqrt(max(2*rad*depth - depth*depth, 0)); // (3.55)
  end contactLength;

  function outwardRate
    "Outward sinkage rate min((d - d*)/(0.5*l), tan(phi_G))*|v| (3.53) with phi_G = phi - alpha (3.54); 0 below d* (3.52)"
    input Real d_t(unit="m") "Total sinkage d";
    input Real d_min(unit="m") "Minimum sinkage d* (3.52)";
    input Real len(unit="m") "Contact length l (3.55)";
    input Real v_travel(unit="m/s") "Longitudinal wheel velocity v_c|0,x";
    input Real tan_alpha(unit="1") "tan(alpha), alpha the inclination of the ground in the driving direction";
    input Real tan_phi(unit="1") "tan(phi), phi the internal friction angle";
    input Real len_min(unit="m") "Floor of l in the division";
    output Real rate(unit="m/s") "Outward sinkage rate d_out >= 0";
  protected
    Real tan_phi_G(unit="1") "tan(phi - alpha) (3.54), from the tangents";
  algorithm
    tan_phi_G := (tan_phi - tan_alpha)/(1 + tan_phi*tan_alpha); // (3.54)
    rate := min(max(d_t - d_min, 0)/(0.5*max(len, len_min)), max(tan_phi_G, 0))*abs(v_travel); // (3.53)
  end outwardRate;

  function peakShare
    "Share min(max((d_peak - d_eff)/Delta_el, 0), 1) of the outward rate that lowers the peak sinkage (3.57)"
    input Real d_p(unit="m") "Peak sinkage state";
    input Real d_e(unit="m") "Effective sinkage";
    input Real layer(unit="m") "Elastic layer Delta_el";
    output Real share(unit="1") "Share in [0, 1]";
  algorithm
    share := min(max((d_p - d_e)/max(layer, 1e-12), 0), 1); // (3.57)
  end peakShare;

  function tractionShare
    "(3.63) divided by w*tau_max*x_e: the mean of 1 - exp(-j/k_j) over the patch [0, x_e], j rising linearly from 0 to |j_m| at x_m (Figure 3.7)"
    input Real shear(unit="m") "Shear length j_m (3.61)";
    input Real point(unit="m") "Shear point x_m (3.62)";
    input Real x_exit(unit="m") "Patch length x_e = l";
    input Real kj(unit="m") "Shear deformation modulus k_j";
    output Real share(unit="1") "Share of the maximum traction in [0, 1]";
  protected
    Real u(unit="1") "Exponent: |j_m|*x_e/(x_m*k_j) beyond the patch, |j_m|/k_j within";
    Real e(unit="1") "exp(-u)";
    Real gu(unit="1") "(1 - exp(-u))/u, 1 at u = 0";
  algorithm
    u := noEvent(if point > x_exit then abs(shear)*x_exit/(point*kj) else abs(shear)/kj);
    e := exp(-u);
    gu := noEvent(if u < 1e-6 then 1 - u/2 + u*u/6 else (1 - e)/u);
    // (3.63): x_m > x_e, the ramp leaves the patch; x_m <= x_e, ramp then plateau. The
    // printed last term of the second case, -exp(-j_m/k_j), has its sign slipped:
    // +exp(-j_m/k_j) makes the two cases meet at x_m = x_e
    share := noEvent(if point > x_exit then 1 - gu else (1 - e) + (point/x_exit)*(e - gu));
  end tractionShare;

  function shearPointTarget
    "Target max((v/v_sl)*j_m, 0) of the shear-point filter (3.62), v_sl kept at least v_min away from 0"
    input Real v_travel(unit="m/s") "Longitudinal wheel velocity v_c|0,x";
    input Real slip_speed(unit="m/s") "Slip velocity v_sl";
    input Real shear(unit="m") "Shear length j_m";
    input Real v_min(unit="m/s") "Floor of |v_sl|";
    output Real target(unit="m") "Target of x_m";
  protected
    Real v_reg(unit="m/s") "Regularized slip velocity";
  algorithm
    v_reg := noEvent(if slip_speed >= 0 then max(slip_speed, v_min) else min(slip_speed, -v_min));
    target := max(v_travel*shear/v_reg, 0); // (3.62)
  end shearPointTarget;

  function passiveResistance
    "Passive earth pressure F_res = b_res*(0.5*rho*g*d^2*K^2 + 2*c*d*K), K = tan(pi/4 + phi/2) (3.64)"
    input Real d_t(unit="m") "Total sinkage d";
    input Real density(unit="kg/m3") "Soil density rho";
    input Real grav(unit="m/s2") "Gravitational acceleration";
    input Real kp(unit="1") "tan(pi/4 + phi/2)";
    input Real cohesion(unit="Pa") "Cohesion";
    input Real width_res(unit="m") "Width the resistance (3.64), a force per width, acts on";
    output Real force(unit="N") "Maximum resistance force";
  protected
    Real depth(unit="m") "max(d, 0)";
  algorithm
    depth := max(d_t, 0);
    force := width_res*(0.5*density*grav*depth*depth*kp*kp + 2*cohesion*depth*kp); // (3.64)
  end passiveResistance;

end TerRA;
