partial model SoilParameters
  "The soil parameters of the contact laws TerRA (terra_*, loose dry sand: the reasons for each value in the header of SingleWheelRig.mo) and Bekker-Wong (bw_*, Wong's dry sand, [Won08] Table 2.3), declared once: WheelContact and the plants that pass them to it extend this"
  // TerRA (3.41)-(3.66)
  parameter Real terra_k_s = 58394 "TerRA virgin-curve coefficient k_s (3.44) [N/m^k_exp]: Bekker rigid-wheel law for Wong's dry sand";
  parameter Units.Ratio terra_k_exp = 1.6 "TerRA virgin-curve exponent k_exp (3.44): (2n+1)/2 for n = 1.1";
  parameter Units.TranslationalSpringConstant terra_k_el = 2e5 "TerRA elastic-layer stiffness k_el (3.45), (3.47)";
  parameter Units.Ratio terra_k_d = 0.2 "TerRA damping ratio k_d of (3.48) (applied to 2*sqrt(k_s*m) with m the mass the wheel carries, k_s in its own units)";
  parameter Units.Angle terra_phi = 0.488692190558412 "TerRA internal friction angle phi (28 deg): tau_max (3.33), (3.54), (3.64)";
  parameter Units.Pressure terra_coh = 0 "TerRA cohesion c (3.33), (3.64): dry loose sand";
  parameter Units.Density terra_rho = 1500 "TerRA soil density rho (3.64): loose sand";
  parameter Units.Length terra_k_j = 0.04 "TerRA shear deformation modulus k_j (3.63)";
  parameter Units.Time terra_T_xm = 1 "TerRA time constant T of the shear-point filter (3.62)";
  parameter Units.Velocity terra_k_v = 0.005 "TerRA slip-velocity stretch k_v of the traction tanh (3.66)";
  parameter Units.Ratio terra_k_sls_max = 0.15 "TerRA maximum slip-sinkage coefficient k_sls,max (3.51)";
  parameter Units.Length terra_k_sls_0 = 0.08 "TerRA total sinkage k_sls,0 at which slip-sinkage stops (3.51)";
  parameter Units.Ratio terra_k_sls_exp = 1 "TerRA slip-sinkage exponent k_sls,exp (3.51)";
  parameter Units.Length terra_b_res = 1 "TerRA width of the passive earth pressure (3.64) (printed per unit width; 1 m uses it as printed)";
  parameter Units.InverseVelocity terra_k_P = 20 "TerRA resistance PI proportional gain k_P (3.65)";
  parameter Units.RateConstant terra_k_I = 10 "TerRA resistance PI integral gain k_I (3.65)";
  parameter Units.Ratio terra_k_aw = 1 "TerRA resistance PI anti-windup gain k_aw (3.65)";
  parameter Units.Time terra_T_peak = 0.005 "TerRA regularization: time constant pulling d_peak onto d_eff on the virgin curve (integration drift)";
  parameter Units.Length terra_d_guard = 1e-4 "TerRA regularization: d_nEff below which the outward rate (3.58) fades out, keeping d_nEff >= 0";
  parameter Units.Velocity terra_v_min = 1e-4 "TerRA regularization: floor of |v_sl| in the shear-point target (3.62)";
  parameter Units.Length terra_l_min = 1e-3 "TerRA regularization: floor of the contact length in divisions (3.53), (3.63)";
  parameter Units.Force terra_F_ramp = 10 "TerRA regularization: spring force over which the damping (3.48) sets in at touchdown (else a force step of k_d*2*sqrt(k_s*m)*v_impact)";
  // Bekker-Wong (3.32)-(3.40)
  parameter Units.Ratio bw_n = 1.1 "Bekker sinkage exponent n (3.32)";
  parameter Real bw_k_c = 990 "Bekker cohesive modulus k_c (3.32) [N/m^(n+1)]";
  parameter Real bw_k_phi = 1528430 "Bekker frictional modulus k_phi (3.32) [N/m^(n+2)]";
  parameter Units.Pressure bw_coh = 1040 "Cohesion c (3.33)";
  parameter Units.Angle bw_phi = 0.488692190558412 "Angle of internal friction phi (28 deg) (3.33)";
  parameter Units.Length bw_k_j = 0.025 "Shear deformation modulus k_j (3.34): 2.5 cm for loose sand [Won08]";
  parameter Units.TranslationalDampingConstant bw_d_damp = 800 "Vertical damper in the normal force (about critical for the 10 kN/m tangent stiffness at the static sinkage and a sixth of the rover mass)";
  parameter Units.Velocity bw_v_eps = 0.005 "Regularization speed of slip, rolling and compaction direction";
  parameter Units.Force bw_F_ramp = 10 "Normal force of (3.35) over which the damper sets in at touchdown (else a force step of bw_d_damp*v_impact)";
end SoilParameters;
