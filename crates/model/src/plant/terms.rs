//! The right-hand side's physics terms (docs/model.md "Chambers", "Motion"), each written once
//! as its value together with its gradient over the core states; `Mode::eval` assembles them
//! into dz/dt and its Jacobian. A gradient is computed only when the Jacobian is asked for
//! (`jac`) and is zero otherwise. A new term (a force, a flow) is one more function here and
//! one more line in the assembly.

use crate::orifice::PreparedOrifice;

use super::{Grad, Mode, Motion, Phase, Port, State, MA, ME, MW, PA, PE, PW, V, X};

/// A scalar with its gradient over the core states (zero unless the Jacobian is wanted).
#[derive(Clone, Copy, Debug)]
pub(super) struct Term {
    pub(super) v: f64,
    pub(super) g: Grad,
}

impl Term {
    fn zero() -> Term {
        Term::value(0.0)
    }

    /// A value whose gradient is zero (or not wanted).
    fn value(v: f64) -> Term {
        Term {
            v,
            g: Grad::zeros(),
        }
    }
}

#[inline]
fn unit(i: usize) -> Grad {
    let mut g = Grad::zeros();
    g[i] = 1.0;
    g
}

/// The chamber temperatures T = p V / (m R) of W, E and A.
#[derive(Clone, Copy, Debug)]
pub(super) struct Temperatures {
    pub(super) w: Term,
    pub(super) e: Term,
    pub(super) a: Term,
}

/// One line's flow G, positive from its first end to its second, and the temperature of the
/// air it carries (the upstream end's).
#[derive(Clone, Copy, Debug)]
pub(super) struct LineFlow {
    pub(super) g: Term,
    pub(super) t_up: Term,
}

impl LineFlow {
    /// A closed line: no flow.
    fn closed() -> LineFlow {
        LineFlow {
            g: Term::zero(),
            t_up: Term::zero(),
        }
    }

    /// The enthalpy flow term G T_up.
    #[inline]
    pub(super) fn enthalpy(&self, jac: bool) -> Term {
        let (g, t) = (self.g, self.t_up);
        Term {
            v: g.v * t.v,
            g: if jac {
                t.v * g.g + g.v * t.g
            } else {
                Grad::zeros()
            },
        }
    }
}

/// An end of a line: a reservoir, or a chamber (the index of its pressure in the state, the
/// pressure and the temperature).
#[derive(Clone, Copy)]
enum End {
    Port(Port),
    Chamber(usize, f64, Term),
}

/// The terms of the table's motion.
#[derive(Clone, Copy, Debug)]
pub(super) struct MotionTerms {
    /// dx/dt.
    pub(super) dx: Term,
    /// dv/dt (zero at rest).
    pub(super) dv: Term,
    /// The friction's power, the bookkeeping's dW_fr/dt.
    pub(super) friction_power: Term,
}

impl<const N: usize> Mode<'_, N> {
    /// The chamber temperatures with their gradients.
    #[inline(always)]
    pub(super) fn temperatures(&self, z: &State<N>, jac: bool) -> Temperatures {
        let pl = self.plant;
        let x = z[X];
        let vw = pl.vol_w(x);
        let ve = pl.vol_e(x);
        let (pw, mw) = (z[PW], z[MW]);
        let (pe, me) = (z[PE], z[ME]);
        let (pa, ma) = (z[PA], z[MA]);
        let tw = pl.temperature(pw, vw, mw);
        let te = pl.temperature(pe, ve, me);
        let ta = pl.temperature(pa, pl.volume_a_m3, ma);
        let mut g_tw = Grad::zeros();
        let mut g_te = Grad::zeros();
        let mut g_ta = Grad::zeros();
        if jac {
            g_tw[X] = tw * pl.piston_area_m2 / vw;
            g_tw[PW] = tw / pw;
            g_tw[MW] = -tw / mw;
            g_te[X] = -te * pl.rod_side_area_m2 / ve;
            g_te[PE] = te / pe;
            g_te[ME] = -te / me;
            g_ta[PA] = ta / pa;
            g_ta[MA] = -ta / ma;
        }
        Temperatures {
            w: Term { v: tw, g: g_tw },
            e: Term { v: te, g: g_te },
            a: Term { v: ta, g: g_ta },
        }
    }

    /// The flow through `line` from `from` to `to` (docs/model.md "Orifice flow").
    #[inline(always)]
    fn line_flow(&self, line: &PreparedOrifice, from: End, to: End, jac: bool) -> LineFlow {
        let pl = self.plant;
        let state = |end: End| match end {
            End::Port(port) => pl.port(port),
            End::Chamber(_, p, t) => (p, t.v),
        };
        let ((p1, t1), (p2, t2)) = (state(from), state(to));
        let f = line.flow(p1, t1, p2, t2);
        let gg = if !jac {
            Grad::zeros()
        } else {
            match (from, to) {
                (End::Chamber(i1, _, a), End::Chamber(i2, _, b)) => {
                    f.dg_dp1 * unit(i1) + f.dg_dt1 * a.g + f.dg_dp2 * unit(i2) + f.dg_dt2 * b.g
                }
                (End::Chamber(i1, _, a), End::Port(_)) => f.dg_dp1 * unit(i1) + f.dg_dt1 * a.g,
                (End::Port(_), End::Chamber(i2, _, b)) => f.dg_dp2 * unit(i2) + f.dg_dt2 * b.g,
                (End::Port(_), End::Port(_)) => Grad::zeros(),
            }
        };
        let upstream = |end: End| match end {
            End::Port(port) => Term::value(pl.port(port).1),
            End::Chamber(_, _, t) => t,
        };
        LineFlow {
            g: Term { v: f.g, g: gg },
            t_up: if f.g >= 0.0 {
                upstream(from)
            } else {
                upstream(to)
            },
        }
    }

    /// The three lines' flows: line 1 into W, line 2 out of E, line 3 from E to A (closed
    /// under eq 8, whose closed form replaces it).
    #[inline(always)]
    pub(super) fn line_flows(
        &self,
        z: &State<N>,
        t: &Temperatures,
        eq8: bool,
        jac: bool,
    ) -> [LineFlow; 3] {
        let pl = self.plant;
        let w = End::Chamber(PW, z[PW], t.w);
        let e = End::Chamber(PE, z[PE], t.e);
        let a = End::Chamber(PA, z[PA], t.a);
        let l1 = match self.phase.line1() {
            None => LineFlow::closed(),
            Some(port) => self.line_flow(&pl.line1, End::Port(port), w, jac),
        };
        let l2 = match self.phase.line2() {
            None => LineFlow::closed(),
            Some(port) => self.line_flow(&pl.line2, e, End::Port(port), jac),
        };
        let l3 = if !self.phase.line3() || eq8 {
            LineFlow::closed()
        } else {
            self.line_flow(&pl.line3, e, a, jac)
        };
        [l1, l2, l3]
    }

    /// Wall heat exchange into W, E and A: q = h A (T_wall - T) (zero without `[heat]`; A's
    /// under eq 8 too).
    #[inline(always)]
    pub(super) fn wall_heat(&self, x: f64, t: &Temperatures, eq8: bool, jac: bool) -> [Term; 3] {
        let pl = self.plant;
        let (tw, te, ta) = (t.w.v, t.e.v, t.a.v);
        let (g_tw, g_te, g_ta) = (t.w.g, t.e.g, t.a.g);
        let (mut qw, mut qe, mut qa) = (0.0, 0.0, 0.0);
        let (mut gqw, mut gqe, mut gqa) = (Grad::zeros(), Grad::zeros(), Grad::zeros());
        if let Some((h, t_wall)) = pl.wall_heat {
            let pi_d = std::f64::consts::PI * pl.bore_m;
            let aw = 2.0 * pl.piston_area_m2 + pi_d * (pl.dead_length_work_m + x);
            let ae =
                2.0 * pl.rod_side_area_m2 + pi_d * (pl.stroke_m + pl.dead_length_exhaust_m - x);
            qw = h * aw * (t_wall - tw);
            qe = h * ae * (t_wall - te);
            if !eq8 {
                qa = h * pl.wall_area_a_m2 * (t_wall - ta);
            }
            if jac {
                gqw = -h * aw * g_tw + h * pi_d * (t_wall - tw) * unit(X);
                gqe = -h * ae * g_te - h * pi_d * (t_wall - te) * unit(X);
                if !eq8 {
                    gqa = -h * pl.wall_area_a_m2 * g_ta;
                }
            }
        }
        [
            Term { v: qw, g: gqw },
            Term { v: qe, g: gqe },
            Term { v: qa, g: gqa },
        ]
    }

    /// The speed that moves the chamber walls and its derivative by v: (v, 1) sliding, (0, 0)
    /// at rest.
    #[inline(always)]
    pub(super) fn wall_speed(&self, v: f64) -> (f64, f64) {
        match self.motion {
            Motion::Stick => (0.0, 0.0),
            _ => (v, 1.0),
        }
    }

    /// W's energy balance: dp_W/dt = (k R e_1 + (k-1) q_W - k p_W F_p v) / V_W.
    #[inline(always)]
    pub(super) fn work_pressure(&self, z: &State<N>, e1: &Term, qw: &Term, jac: bool) -> Term {
        let pl = self.plant;
        let (k, r) = (pl.adiabatic_index, pl.gas_constant_j_kg_k);
        let (v_eff, mv) = self.wall_speed(z[V]);
        let (pw, vw) = (z[PW], pl.vol_w(z[X]));
        let num_w = k * r * e1.v + (k - 1.0) * qw.v - k * pw * pl.piston_area_m2 * v_eff;
        let g = if jac {
            let mut gnw = k * r * e1.g + (k - 1.0) * qw.g;
            gnw[PW] -= k * pl.piston_area_m2 * v_eff;
            gnw[V] -= k * pw * pl.piston_area_m2 * mv;
            let mut gdpw = gnw / vw;
            gdpw[X] -= num_w / (vw * vw) * pl.piston_area_m2;
            gdpw
        } else {
            Grad::zeros()
        };
        Term { v: num_w / vw, g }
    }

    /// E's energy balance: dp_E/dt = (-k R (e_2 + e_3) + (k-1) q_E + k p_E F_R v) / V_E
    /// (d(1/V_E)/dx = +F_R / V_E^2).
    #[inline(always)]
    pub(super) fn exhaust_pressure_rate(
        &self,
        z: &State<N>,
        e2: &Term,
        e3: &Term,
        qe: &Term,
        jac: bool,
    ) -> Term {
        let pl = self.plant;
        let (k, r) = (pl.adiabatic_index, pl.gas_constant_j_kg_k);
        let (v_eff, mv) = self.wall_speed(z[V]);
        let (pe, ve) = (z[PE], pl.vol_e(z[X]));
        let num_e =
            k * r * (-e2.v - e3.v) + (k - 1.0) * qe.v + k * pe * pl.rod_side_area_m2 * v_eff;
        let g = if jac {
            let mut gne = -k * r * (e2.g + e3.g) + (k - 1.0) * qe.g;
            gne[PE] += k * pl.rod_side_area_m2 * v_eff;
            gne[V] += k * pe * pl.rod_side_area_m2 * mv;
            let mut gdpe = gne / ve;
            gdpe[X] += num_e / (ve * ve) * pl.rod_side_area_m2;
            gdpe
        } else {
            Grad::zeros()
        };
        Term { v: num_e / ve, g }
    }

    /// A's energy balance: dp_A/dt = (k R e_3 + (k-1) q_A) / V_A.
    #[inline(always)]
    pub(super) fn additional_pressure_rate(&self, e3: &Term, qa: &Term, jac: bool) -> Term {
        let pl = self.plant;
        let (k, r) = (pl.adiabatic_index, pl.gas_constant_j_kg_k);
        let num_a = k * r * e3.v + (k - 1.0) * qa.v;
        let g = if jac {
            let gna = k * r * e3.g + (k - 1.0) * qa.g;
            gna / pl.volume_a_m3
        } else {
            Grad::zeros()
        };
        Term {
            v: num_a / pl.volume_a_m3,
            g,
        }
    }

    /// The table (docs/model.md "Motion"): dx/dt = v, m dv/dt = F - sign(v) F_dry - k_v v
    /// while sliding, and the friction's power; `friction` also computes that power's gradient.
    #[inline(always)]
    pub(super) fn motion_terms(&self, z: &State<N>, friction: bool, jac: bool) -> MotionTerms {
        let pl = self.plant;
        let v = z[V];
        let pw = z[PW];
        let eq8 = self.phase == Phase::Brake && self.eq8.is_some();
        let (v_eff, _) = self.wall_speed(v);
        let (p_e_force, dpe_dx) = self.exhaust_pressure(z);
        let f = pl.net_force(pw, p_e_force);
        let dry = pl.dry_friction(pw, p_e_force);
        let fric_sign = match self.motion {
            Motion::Stick => 0.0,
            Motion::Forward => 1.0,
            Motion::Backward => -1.0,
        };
        let moving = self.motion != Motion::Stick;
        let fric = fric_sign * dry + pl.viscous_friction_n_s_per_m * v_eff;
        let mut out = MotionTerms {
            dx: Term::value(v_eff),
            dv: Term::zero(),
            friction_power: Term::value(fric * v_eff),
        };
        if moving {
            out.dv.v = (f - fric_sign * dry - pl.viscous_friction_n_s_per_m * v) / pl.mass_kg;
        }
        if jac && moving {
            out.dx.g[V] = 1.0;
            // The dry friction's gradient: the seal term's, along p_W and p_E (x under eq 8).
            let ds = pl.dry_friction_slope(pw, p_e_force);
            let mut g_dry = Grad::zeros();
            g_dry[PW] = ds;
            if eq8 {
                g_dry[X] = -ds * dpe_dx;
            } else {
                g_dry[PE] = -ds;
            }
            let mut gf = Grad::zeros();
            gf[PW] = pl.piston_area_m2;
            if eq8 {
                gf[X] = -pl.rod_side_area_m2 * dpe_dx;
            } else {
                gf[PE] = -pl.rod_side_area_m2;
            }
            gf -= fric_sign * g_dry;
            gf[V] = -pl.viscous_friction_n_s_per_m;
            out.dv.g = gf / pl.mass_kg;
            if friction {
                let mut gw = fric_sign * v * g_dry;
                gw[V] = fric_sign * dry + 2.0 * pl.viscous_friction_n_s_per_m * v;
                out.friction_power.g = gw;
            }
        }
        out
    }
}

/// The bookkeeping's flows through the lines: supply mass in, enthalpy in from S, enthalpy
/// out to B and mass out to B (`[MSUP, H1, H2, M2]`), from the line flows and their enthalpy
/// terms (line 1 into W, line 2 out of E).
#[inline(always)]
pub(super) fn port_flows(
    phase: Phase,
    cp: f64,
    g: [&Term; 2],
    e: [&Term; 2],
    jac: bool,
) -> [Term; 4] {
    let [a1s, a1b, a2s, a2b] = port_signs(phase);
    let (g1, g2, e1, e2) = (g[0], g[1], e[0], e[1]);
    let mut out = [
        Term::value(a1s * g1.v + a2s * g2.v),
        Term::value(cp * (a1s * e1.v + a2s * e2.v)),
        Term::value(cp * (a1b * e1.v + a2b * e2.v)),
        Term::value(a1b * g1.v + a2b * g2.v),
    ];
    if jac {
        out[0].g = a1s * g1.g + a2s * g2.g;
        out[1].g = cp * (a1s * e1.g + a2s * e2.g);
        out[2].g = cp * (a1b * e1.g + a2b * e2.g);
        out[3].g = a1b * g1.g + a2b * g2.g;
    }
    out
}

/// Signs that turn the line flows (line 1 into W, line 2 out of E) into the bookkeeping's
/// supply inflow and atmosphere outflow: `[line 1 from S, line 1 to B, line 2 from S, line 2
/// to B]`, 0 where the line does not lead there.
#[inline]
fn port_signs(phase: Phase) -> [f64; 4] {
    let is = |p: Option<Port>, want: Port| if p == Some(want) { 1.0 } else { 0.0 };
    let (l1, l2) = (phase.line1(), phase.line2());
    [
        is(l1, Port::Supply),
        -is(l1, Port::Ambient),
        -is(l2, Port::Supply),
        is(l2, Port::Ambient),
    ]
}
