//! The plant's right-hand side: three adiabatic chambers, three lines and the table's motion
//! (docs/model.md "Chambers", "Motion"), with the analytic Jacobian the Rosenbrock method needs.
//!
//! The state is scaled to order one (pressures by the supply pressure, masses by each chamber's
//! mass at supply pressure, energies by `p_M V_W(s)`), so one scalar `atol` fits every component.
//! Dry friction is a mode (`Motion`), never a `signum(v)` in the right-hand side; the valves'
//! state is a `Phase`. Both are switched by events in `sim/run.rs`. Each physics term is written
//! once, as its value with its gradient, in `plant/terms.rs`.
//!
//! The dry friction may grow with the pressure difference across the piston seal,
//! F_dry = P0 + k_s F_p |p_W - p_E| ([`Plant::dry_friction`], `machine.seal_friction`; default
//! k_s = 0, which leaves P0 exactly): measurements on pneumatic cylinders find the chamber
//! pressures setting the static and the Coulomb friction of the seals (Tran and Yanada,
//! "Dynamic friction behaviors of pneumatic cylinders", Intelligent Control and Automation 4
//! (2013), doi:10.4236/ica.2013.42022); docs/model.md "Motion" gives the law and its reading.
//!
//! Two sizes of the same plant: [`CORE`] (8 states: what the motion depends on, the one a
//! design run integrates) and [`FULL`] (14: the core plus six quadratures of the energy and
//! mass bookkeeping, for the balance checks). The quadratures feed nothing back and stay out
//! of the error norm (`System::implicit_dim`), so both sizes take the same steps and give the
//! same core trajectory; the core size skips a third of the vector work of every stage.

use nalgebra::{SMatrix, SVector};

use crate::ode::{Events, System, MAX_EVENTS};
use crate::orifice::PreparedOrifice;
use crate::params::{Connection, Params};

mod terms;
#[cfg(test)]
mod tests;

use terms::{port_flows, Term};

/// State components with the bookkeeping quadratures.
pub const FULL: usize = 14;
/// State components the dynamics depend on (x, v and the three chambers' p and m).
pub const CORE: usize = 8;
/// The (scaled) state vector.
pub type State<const N: usize = FULL> = SVector<f64, N>;
/// Jacobian of the scaled right-hand side.
pub type Jacobian<const N: usize = FULL> = SMatrix<f64, N, N>;

/// Piston displacement x, m.
pub const X: usize = 0;
/// Velocity v, m/s.
pub const V: usize = 1;
/// Working cavity pressure and mass.
pub const PW: usize = 2;
pub const MW: usize = 3;
/// Exhaust cavity pressure and mass.
pub const PE: usize = 4;
pub const ME: usize = 5;
/// Additional volume pressure and mass.
pub const PA: usize = 6;
pub const MA: usize = 7;
/// Quadratures: mass drawn from the supply S, friction work, enthalpy in from S, enthalpy out
/// to the atmosphere B, heat into the chambers, mass out to B (over whichever lines lead there).
pub const MSUP: usize = 8;
pub const WFR: usize = 9;
pub const H1: usize = 10;
pub const H2: usize = 11;
pub const QH: usize = 12;
pub const M2: usize = 13;

const C: usize = CORE;
type Grad = SVector<f64, C>;

/// Which lines are open, and to what (docs/model.md "The stroke, as events", "The cycle").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Lines 1 (S -> W) and 2 (E -> B) open, line 3 closed: the forward drive.
    Drive,
    /// Lines 1 and 2 closed, line 3 (E <-> A) open: the brake (and the dwell at the stop).
    Brake,
    /// R1, the recovered drive: line 1 W <-> B, line 3 E <-> A, line 2 closed.
    Recovered,
    /// R2, the supplied drive (and the dwell at home): line 1 W <-> B, line 2 S <-> E,
    /// line 3 closed.
    Supplied,
}

/// A reservoir at the far end of a line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Port {
    /// The supply S at (p_M, T_M).
    Supply,
    /// The atmosphere B at (p_B, T_B).
    Ambient,
}

impl Phase {
    /// Where line 1 (from W) leads, if open.
    #[inline]
    pub fn line1(self) -> Option<Port> {
        match self {
            Phase::Drive => Some(Port::Supply),
            Phase::Brake => None,
            Phase::Recovered | Phase::Supplied => Some(Port::Ambient),
        }
    }

    /// Where line 2 (from E) leads, if open.
    #[inline]
    pub fn line2(self) -> Option<Port> {
        match self {
            Phase::Drive => Some(Port::Ambient),
            Phase::Supplied => Some(Port::Supply),
            Phase::Brake | Phase::Recovered => None,
        }
    }

    /// Whether line 3 (E <-> A) is open.
    #[inline]
    pub fn line3(self) -> bool {
        matches!(self, Phase::Brake | Phase::Recovered)
    }
}

/// The friction mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    /// At rest, held by static friction.
    Stick,
    /// Sliding towards the stroke end (v > 0).
    Forward,
    /// Sliding back towards the start (v < 0).
    Backward,
}

/// The paper's eq 8 closed form after the switch: E and A compressed as two isentropic
/// parcels sharing one pressure, `p^(1/k) = c / (V_E(x) + V_A)`, with x_SP (not x) in `c`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eq8 {
    /// V_E(x_SP) p_E,SP^(1/k) + V_A p_PB^(1/k).
    pub c: f64,
    pub p_e_sp: f64,
    pub t_e_sp: f64,
    pub p_a_sp: f64,
    pub t_a_sp: f64,
}

/// What an event function watches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EventKind {
    /// x reaches the switching point (piston coordinate, m).
    SwitchAt(f64),
    /// t reaches the delayed switching time, s.
    SwitchTime(f64),
    /// v returns to zero while sliding forward.
    StopForward,
    /// v returns to zero while sliding back.
    StopBackward,
    /// v falls below a creep speed, m/s: an overdamped table only approaches rest
    /// asymptotically, so this is its stop.
    Creep(f64),
    /// x reaches the stroke end.
    EndOfStroke,
    /// x returns to the start while sliding back.
    StartReached,
    /// x falls to the return switch x_R while sliding back (piston coordinate, m).
    ReturnAt(f64),
    /// |v| falls below a creep speed while sliding back, m/s (a return leg's stall: an
    /// overdamped table creeping towards the point where the net force equals P0).
    CreepBack(f64),
    /// Net pressure force exceeds static friction forward.
    BreakawayForward,
    /// Net pressure force exceeds static friction backward.
    BreakawayBackward,
}

/// Physical quantities at one state, for outputs and event functions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    pub x_m: f64,
    pub v_m_s: f64,
    pub a_m_s2: f64,
    pub p_w_pa: f64,
    pub p_e_pa: f64,
    pub p_a_pa: f64,
    pub t_w_k: f64,
    pub t_e_k: f64,
    pub t_a_k: f64,
    pub net_pressure_force_n: f64,
}

/// Constants of one plant, prepared once per stroke, for a state of `N` ([`CORE`] or [`FULL`])
/// components.
#[derive(Clone, Debug)]
pub struct Plant<const N: usize = FULL> {
    /// Piston area F_P, m^2.
    pub piston_area_m2: f64,
    /// Rod-side annulus area F_R, m^2.
    pub rod_side_area_m2: f64,
    /// Bore D, m.
    pub bore_m: f64,
    /// Dead volume of the working cavity as a length x_01 = V_01 / F_P, m.
    pub dead_length_work_m: f64,
    /// Dead volume of the exhaust cavity as a length x_02 = V_02 / F_R, m.
    pub dead_length_exhaust_m: f64,
    /// Stroke s, m.
    pub stroke_m: f64,
    /// Moving mass m, kg.
    pub mass_kg: f64,
    /// Dry (Coulomb) friction force P_0, N (a force, not a pressure).
    pub dry_friction_n: f64,
    /// Viscous friction coefficient k_v, N s/m.
    pub viscous_friction_n_s_per_m: f64,
    /// The seal friction's growth with the pressure difference across the piston, k_s F_p, m^2
    /// (N per Pa of |p_W - p_E|; 0 unless `machine.seal_friction` is set).
    pub seal_area_m2: f64,
    /// External load force P_load, N (positive against the stroke).
    pub load_force_n: f64,
    /// Ambient pressure p_B, Pa.
    pub ambient_pressure_pa: f64,
    /// Ambient temperature T_B, K.
    pub ambient_temperature_k: f64,
    /// Supply pressure p_M, Pa.
    pub supply_pressure_pa: f64,
    /// Supply temperature T_M, K.
    pub supply_temperature_k: f64,
    /// Adiabatic index k (dimensionless).
    pub adiabatic_index: f64,
    /// Specific gas constant R, J/(kg K).
    pub gas_constant_j_kg_k: f64,
    /// Specific heat at constant pressure c_p = k R / (k - 1), J/(kg K).
    pub cp_j_kg_k: f64,
    /// Additional volume V_A, m^3.
    pub volume_a_m3: f64,
    pub line1: PreparedOrifice,
    pub line2: PreparedOrifice,
    pub line3: PreparedOrifice,
    /// Heat transfer coefficient h, W/(m^2 K), and wall temperature T_wall, K, when wall heat
    /// exchange is on.
    pub wall_heat: Option<(f64, f64)>,
    /// Wall area of the additional volume A_A (sphere of the same volume), m^2.
    pub wall_area_a_m2: f64,
    pub connection: Connection,
    /// Physical value of one unit of each scaled state component.
    pub scale: State<N>,
    /// 1 / scale.
    inv_scale: State<N>,
    /// scale[c] / scale[r]: turns the physical Jacobian into the scaled one.
    jac_scale: Jacobian<N>,
}

impl<const N: usize> Plant<N> {
    pub fn new(p: &Params) -> Plant<N> {
        const { assert!(N == CORE || N == FULL, "a plant has CORE or FULL states") };
        let cyl = &p.cylinder;
        let fp = cyl.piston_area_m2();
        let fr = cyl.rod_side_area_m2();
        let k = p.gas.adiabatic_index;
        let r = p.gas.gas_constant_j_kg_k;
        let band = p.solver.linear_band;
        let x01 = cyl.dead_volume_work_m3 / fp;
        let x02 = cyl.dead_volume_exhaust_m3 / fr;
        let p_m = p.supply.pressure_pa;
        let t_b = p.ambient.temperature_k;
        let v_a = p.recovery.volume_m3;
        let vw_max = fp * (x01 + cyl.stroke_m);
        let ve_max = fr * (cyl.stroke_m + x02);
        let m_ref = |v: f64| p_m * v / (r * t_b);
        // The full plant's scales; the core plant takes the first CORE.
        let mut scale = State::<FULL>::zeros();
        scale[X] = cyl.stroke_m;
        scale[V] = 1.0;
        scale[PW] = p_m;
        scale[MW] = m_ref(vw_max);
        scale[PE] = p_m;
        scale[ME] = m_ref(ve_max);
        scale[PA] = p_m;
        scale[MA] = m_ref(v_a);
        scale[MSUP] = m_ref(vw_max);
        scale[M2] = m_ref(ve_max);
        for i in [WFR, H1, H2, QH] {
            scale[i] = p_m * vw_max;
        }
        let scale = State::<N>::from_fn(|i, _| scale[i]);
        Plant {
            piston_area_m2: fp,
            rod_side_area_m2: fr,
            bore_m: cyl.bore_m,
            dead_length_work_m: x01,
            dead_length_exhaust_m: x02,
            stroke_m: cyl.stroke_m,
            mass_kg: p.machine.mass_kg,
            dry_friction_n: p.machine.dry_friction_n,
            viscous_friction_n_s_per_m: p.machine.viscous_friction_n_s_m,
            seal_area_m2: p.machine.seal_friction * fp,
            load_force_n: p.machine.load_force_n,
            ambient_pressure_pa: p.ambient.pressure_pa,
            ambient_temperature_k: t_b,
            supply_pressure_pa: p_m,
            supply_temperature_k: p.supply.temperature_k,
            adiabatic_index: k,
            gas_constant_j_kg_k: r,
            cp_j_kg_k: k * r / (k - 1.0),
            volume_a_m3: v_a,
            line1: p.lines.supply.prepare(&p.gas, band),
            line2: p.lines.exhaust.prepare(&p.gas, band),
            line3: p.lines.recovery.prepare(&p.gas, band),
            wall_heat: p
                .heat
                .as_ref()
                .map(|h| (h.coefficient_w_m2_k, h.wall_temperature_k)),
            wall_area_a_m2: (36.0 * std::f64::consts::PI).cbrt() * v_a.powf(2.0 / 3.0),
            connection: p.recovery.connection,
            scale,
            inv_scale: scale.map(|s| 1.0 / s),
            jac_scale: Jacobian::<N>::from_fn(|r, c| scale[c] / scale[r]),
        }
    }

    /// Force resolution, N: pressure forces balance only to round-off (1e-9 of the supply
    /// force), so at rest a net force within `dry_friction_n + force_eps()` does not move the
    /// table, and a breakaway is a crossing of that level (for P_0 = 0 too, where the start is
    /// balanced).
    #[inline]
    pub fn force_eps(&self) -> f64 {
        1e-9 * self.supply_pressure_pa * self.piston_area_m2
    }

    /// The dry friction at the chamber pressures `p_w`, `p_e`, N (docs/model.md "Motion"):
    /// P0 + k_s F_p |p_W - p_E|, the static friction too. With k_s = 0 it is P0 exactly.
    #[inline]
    pub fn dry_friction(&self, p_w: f64, p_e: f64) -> f64 {
        self.dry_friction_n + self.seal_area_m2 * (p_w - p_e).abs()
    }

    /// d(dry friction)/dp_W (= -d/dp_E), N/Pa: k_s F_p sign(p_W - p_E), 0 at equal pressures.
    #[inline]
    fn dry_friction_slope(&self, p_w: f64, p_e: f64) -> f64 {
        let d = p_w - p_e;
        if d > 0.0 {
            self.seal_area_m2
        } else if d < 0.0 {
            -self.seal_area_m2
        } else {
            0.0
        }
    }

    /// Pressure and temperature of a reservoir, Pa and K.
    #[inline]
    pub fn port(&self, port: Port) -> (f64, f64) {
        match port {
            Port::Supply => (self.supply_pressure_pa, self.supply_temperature_k),
            Port::Ambient => (self.ambient_pressure_pa, self.ambient_temperature_k),
        }
    }

    /// Working cavity volume V_W(x), m^3.
    #[inline]
    pub fn vol_w(&self, x: f64) -> f64 {
        self.piston_area_m2 * (self.dead_length_work_m + x)
    }

    /// Exhaust cavity volume V_E(x), m^3.
    #[inline]
    pub fn vol_e(&self, x: f64) -> f64 {
        self.rod_side_area_m2 * (self.stroke_m + self.dead_length_exhaust_m - x)
    }

    /// The physical state from the scaled one.
    #[inline]
    pub fn unscale(&self, y: &State<N>) -> State<N> {
        y.component_mul(&self.scale)
    }

    /// The scaled state from the physical one.
    #[inline]
    pub fn rescale(&self, z: &State<N>) -> State<N> {
        z.component_div(&self.scale)
    }

    /// The physical state at the start of a stroke (docs/model.md "The stroke, as events", 1).
    pub fn initial_state(&self, p: &Params) -> State<N> {
        let mut z = State::<N>::zeros();
        let p_w = self.ambient_pressure_pa;
        let p_e = p.cylinder.initial_pressure_exhaust_pa;
        let p_a = p.recovery.precharge_pa;
        z[PW] = p_w;
        z[MW] = self.ambient_mass_kg(p_w, self.vol_w(0.0));
        z[PE] = p_e;
        z[ME] = self.ambient_mass_kg(p_e, self.vol_e(0.0));
        z[PA] = p_a;
        z[MA] = self.ambient_mass_kg(p_a, self.volume_a_m3);
        z
    }

    /// The temperature of the mass `m` of air at pressure `p` in the volume `v`,
    /// T = p V / (m R), K.
    #[inline]
    pub fn temperature(&self, p: f64, v: f64, m: f64) -> f64 {
        p * v / (m * self.gas_constant_j_kg_k)
    }

    /// The mass of air at pressure `p` and ambient temperature in the volume `v`,
    /// m = p V / (R T_B), kg.
    pub fn ambient_mass_kg(&self, p: f64, v: f64) -> f64 {
        p * v / (self.gas_constant_j_kg_k * self.ambient_temperature_k)
    }

    /// Net pressure force on the piston (positive forward), N.
    #[inline]
    pub fn net_force(&self, p_w: f64, p_e: f64) -> f64 {
        p_w * self.piston_area_m2
            - p_e * self.rod_side_area_m2
            - self.ambient_pressure_pa * (self.piston_area_m2 - self.rod_side_area_m2)
            - self.load_force_n
    }

    /// Total internal energy of the gas in W, E and A, J (U = p V / (k - 1)).
    pub fn internal_energy(&self, z: &State<N>) -> f64 {
        (z[PW] * self.vol_w(z[X]) + z[PE] * self.vol_e(z[X]) + z[PA] * self.volume_a_m3)
            / (self.adiabatic_index - 1.0)
    }
}

/// One mode of the stroke: the valves' phase, the friction mode and the watched events.
#[derive(Clone, Copy, Debug)]
pub struct Mode<'a, const N: usize = FULL> {
    pub plant: &'a Plant<N>,
    pub phase: Phase,
    pub motion: Motion,
    pub eq8: Option<Eq8>,
    pub events: [Option<EventKind>; MAX_EVENTS],
}

impl<const N: usize> Mode<'_, N> {
    /// Exhaust-side pressure p_E and its x-derivative under eq 8, or the state's own.
    #[inline]
    fn exhaust_pressure(&self, z: &State<N>) -> (f64, f64) {
        match (self.phase, self.eq8) {
            (Phase::Brake, Some(e)) => {
                let pl = self.plant;
                let vt = pl.vol_e(z[X]) + pl.volume_a_m3;
                let p = (e.c / vt).powf(pl.adiabatic_index);
                (p, pl.adiabatic_index * p * pl.rod_side_area_m2 / vt)
            }
            _ => (z[PE], 0.0),
        }
    }

    /// Physical quantities at the (physical) state `z`.
    pub fn derived(&self, z: &State<N>) -> Derived {
        let pl = self.plant;
        let x = z[X];
        let (p_e, _) = self.exhaust_pressure(z);
        let (p_a, t_e, t_a) = match (self.phase, self.eq8) {
            (Phase::Brake, Some(e)) => {
                let ex = (pl.adiabatic_index - 1.0) / pl.adiabatic_index;
                (
                    p_e,
                    e.t_e_sp * (p_e / e.p_e_sp).powf(ex),
                    e.t_a_sp * (p_e / e.p_a_sp).powf(ex),
                )
            }
            _ => (
                z[PA],
                pl.temperature(z[PE], pl.vol_e(x), z[ME]),
                pl.temperature(z[PA], pl.volume_a_m3, z[MA]),
            ),
        };
        let f = pl.net_force(z[PW], p_e);
        let dry = pl.dry_friction(z[PW], p_e);
        let a = match self.motion {
            Motion::Stick => 0.0,
            Motion::Forward => (f - dry - pl.viscous_friction_n_s_per_m * z[V]) / pl.mass_kg,
            Motion::Backward => (f + dry - pl.viscous_friction_n_s_per_m * z[V]) / pl.mass_kg,
        };
        Derived {
            x_m: x,
            v_m_s: z[V],
            a_m_s2: a,
            p_w_pa: z[PW],
            p_e_pa: p_e,
            p_a_pa: p_a,
            t_w_k: pl.temperature(z[PW], pl.vol_w(x), z[MW]),
            t_e_k: t_e,
            t_a_k: t_a,
            net_pressure_force_n: f,
        }
    }

    /// dz/dt and (if `jac_out` is given) d(dz/dt)/dz, physical units: the terms of
    /// `plant/terms.rs`, each a value with its gradient, put in their rows. The Jacobian (zero
    /// on entry) is only touched when asked for; the quadratures (rows MSUP..) only when `N`
    /// is [`FULL`].
    #[inline(always)]
    fn eval(&self, z: &State<N>, mut jac_out: Option<&mut Jacobian<N>>) -> State<N> {
        let quad = N == FULL;
        let jac = jac_out.is_some();
        let mut dz = State::<N>::zeros();
        let mut put = |row: usize, t: &Term| {
            dz[row] = t.v;
            if let Some(j) = jac_out.as_deref_mut() {
                for c in 0..C {
                    j[(row, c)] = t.g[c];
                }
            }
        };
        let eq8 = self.phase == Phase::Brake && self.eq8.is_some();
        let temps = self.temperatures(z, jac);
        let [l1, l2, l3] = self.line_flows(z, &temps, eq8, jac);
        let (e1, e2, e3) = (l1.enthalpy(jac), l2.enthalpy(jac), l3.enthalpy(jac));
        let [qw, qe, qa] = self.wall_heat(z[X], &temps, eq8, jac);

        // The chambers' energy and mass balances (E and A frozen under eq 8: closed form).
        put(PW, &self.work_pressure(z, &e1, &qw, jac));
        put(MW, &l1.g);
        if !eq8 {
            put(PE, &self.exhaust_pressure_rate(z, &e2, &e3, &qe, jac));
            let out_of_e = Term {
                v: -l2.g.v - l3.g.v,
                g: if jac { -l2.g.g - l3.g.g } else { Grad::zeros() },
            };
            put(ME, &out_of_e);
            put(PA, &self.additional_pressure_rate(&e3, &qa, jac));
            put(MA, &l3.g);
        }

        let motion = self.motion_terms(z, quad, jac);
        put(X, &motion.dx);
        put(V, &motion.dv);

        if quad {
            let cp = self.plant.cp_j_kg_k;
            let [msup, h1, h2, m2] = port_flows(self.phase, cp, [&l1.g, &l2.g], [&e1, &e2], jac);
            let heat = Term {
                v: qw.v + qe.v + qa.v,
                g: if jac {
                    qw.g + qe.g + qa.g
                } else {
                    Grad::zeros()
                },
            };
            put(MSUP, &msup);
            put(WFR, &motion.friction_power);
            put(H1, &h1);
            put(H2, &h2);
            put(QH, &heat);
            put(M2, &m2);
        }
        dz
    }

    /// Value of event function `kind` at the physical state `z`, time `t`.
    fn event_value(&self, kind: EventKind, t: f64, z: &State<N>) -> f64 {
        let pl = self.plant;
        match kind {
            EventKind::SwitchAt(xs) => (z[X] - xs) / pl.stroke_m,
            EventKind::SwitchTime(ts) => t - ts,
            EventKind::StopForward => -z[V],
            EventKind::StopBackward => z[V],
            EventKind::Creep(v_rest) => v_rest - z[V],
            EventKind::EndOfStroke => (z[X] - pl.stroke_m) / pl.stroke_m,
            EventKind::StartReached => -z[X] / pl.stroke_m,
            EventKind::ReturnAt(xr) => (xr - z[X]) / pl.stroke_m,
            EventKind::CreepBack(v_rest) => z[V] + v_rest,
            EventKind::BreakawayForward | EventKind::BreakawayBackward => {
                let (pe, _) = self.exhaust_pressure(z);
                let f = pl.net_force(z[PW], pe);
                let s = if kind == EventKind::BreakawayForward {
                    1.0
                } else {
                    -1.0
                };
                (s * f - pl.dry_friction(z[PW], pe) - pl.force_eps())
                    / (pl.supply_pressure_pa * pl.piston_area_m2)
            }
        }
    }
}

impl<const N: usize> System<N> for Mode<'_, N> {
    /// The quadratures (MSUP..) feed nothing back.
    #[inline]
    fn implicit_dim(&self) -> usize {
        C
    }

    #[inline]
    fn rhs(&self, _t: f64, y: &State<N>) -> State<N> {
        let z = self.plant.unscale(y);
        self.eval(&z, None).component_mul(&self.plant.inv_scale)
    }

    fn jacobian(&self, t: f64, y: &State<N>) -> Jacobian<N> {
        let mut j = Jacobian::<N>::zeros();
        self.rhs_and_jacobian(t, y, &mut j);
        j
    }

    fn rhs_and_jacobian(&self, _t: f64, y: &State<N>, j: &mut Jacobian<N>) -> State<N> {
        let z = self.plant.unscale(y);
        j.as_mut_slice().fill(0.0);
        let dz = self.eval(&z, Some(j));
        // Only the core columns are non-zero.
        let s = &self.plant.jac_scale.as_slice()[..C * N];
        for (v, s) in j.as_mut_slice()[..C * N].iter_mut().zip(s) {
            *v *= s;
        }
        dz.component_mul(&self.plant.inv_scale)
    }
}

impl<const N: usize> Events<N> for Mode<'_, N> {
    fn count(&self) -> usize {
        self.events.iter().take_while(|e| e.is_some()).count()
    }

    fn eval(&self, t: f64, y: &State<N>, g: &mut [f64; MAX_EVENTS]) {
        let z = self.plant.unscale(y);
        for (gi, e) in g.iter_mut().zip(self.events.iter()) {
            if let Some(kind) = e {
                *gi = self.event_value(*kind, t, &z);
            }
        }
    }
}
