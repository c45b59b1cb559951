//! Orifice flow through a pneumatic line (docs/model.md "Orifice flow"): the paper's mu-f law and
//! ISO 6358, both with the linearised band below sigma = 1, flow in either direction, and the
//! partial derivatives the Rosenbrock integrator's analytic Jacobian needs.

use crate::params::{Gas, Orifice, ANR_TEMPERATURE_K};

/// Mass flow from side 1 to side 2 (negative when it runs 2 -> 1) with its partial derivatives.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flow {
    /// G, kg/s, positive from 1 to 2.
    pub g: f64,
    pub dg_dp1: f64,
    pub dg_dp2: f64,
    pub dg_dt1: f64,
    pub dg_dt2: f64,
}

/// The mu-f law's critical pressure ratio beta = (2/(k+1))^(k/(k-1)) (~0.528 for k = 1.4).
pub fn critical_ratio(gas: &Gas) -> f64 {
    let k = gas.adiabatic_index;
    (2.0 / (k + 1.0)).powf(k / (k - 1.0))
}

/// The ISO 6358 orifice (m = 0.5) that passes the same choked mass flow as the mu-f orifice
/// (`area_m2`, `flow_coefficient`) at any common upstream state, with b = beta.
///
/// Both choked flows scale as p_u / sqrt(T_u), so the match holds at every upstream temperature
/// and needs no reference temperature: C = mu f sqrt(2k/((k-1)R)) sqrt(phi(beta)) / (rho_0 sqrt(T_0)).
pub fn matched_iso(area_m2: f64, flow_coefficient: f64, gas: &Gas) -> Orifice {
    let k = gas.adiabatic_index;
    let r = gas.gas_constant_j_kg_k;
    let beta = critical_ratio(gas);
    let phi_beta = beta.powf(2.0 / k) - beta.powf((k + 1.0) / k);
    let choked_per_pu_sqrt_tu =
        flow_coefficient * area_m2 * (2.0 * k / ((k - 1.0) * r)).sqrt() * phi_beta.sqrt();
    Orifice::Iso6358 {
        sonic_conductance_m3_s_pa: choked_per_pu_sqrt_tu
            / (gas.anr_density() * ANR_TEMPERATURE_K.sqrt()),
        critical_ratio: beta,
        exponent: 0.5,
    }
}

impl Orifice {
    /// Precompute everything `flow` needs that does not depend on the state.
    ///
    /// `band` is the width of the linearised band below sigma = 1 (docs/model.md: 1 - sigma < band);
    /// it must lie in (0, 1), since without it both laws have an infinite slope at sigma = 1.
    pub fn prepare(&self, gas: &Gas, band: f64) -> PreparedOrifice {
        assert!(
            band > 0.0 && band < 1.0,
            "orifice linear band must lie in (0, 1), got {band}"
        );
        let k = gas.adiabatic_index;
        let r = gas.gas_constant_j_kg_k;
        let (coefficient, law) = match *self {
            Orifice::MuF {
                area_m2,
                flow_coefficient,
            } => {
                let beta = critical_ratio(gas);
                let mut law = Law::MuF {
                    k_plus_1: k + 1.0,
                    inv_2k: 0.5 / k,
                    half_e: 0.5 * (k - 1.0) / k,
                    beta,
                    h_beta: 0.0,
                    powers: Powers::cached(1.0 / k, beta),
                };
                // h(beta) by the subsonic branch itself, so G is continuous at beta to rounding.
                let h_beta = law.shape(beta).0;
                if let Law::MuF { h_beta: hb, .. } = &mut law {
                    *hb = h_beta;
                }
                (
                    flow_coefficient * area_m2 * (2.0 * k / ((k - 1.0) * r)).sqrt(),
                    law,
                )
            }
            Orifice::Iso6358 {
                sonic_conductance_m3_s_pa,
                critical_ratio,
                exponent,
            } => (
                sonic_conductance_m3_s_pa * gas.anr_density() * ANR_TEMPERATURE_K.sqrt(),
                Law::Iso {
                    b: critical_ratio,
                    inv_one_minus_b: 1.0 / (1.0 - critical_ratio),
                    m: exponent,
                    m_is_half: exponent == 0.5,
                },
            ),
        };
        let h_edge = law.shape(1.0 - band).0;
        PreparedOrifice {
            coefficient,
            band,
            edge_slope: h_edge / band,
            law,
        }
    }

    /// Mass flow from side 1 to side 2 with its partial derivatives (see [`PreparedOrifice::flow`]).
    /// Prepares the orifice on every call: in a loop, call [`Orifice::prepare`] once instead.
    pub fn flow(&self, gas: &Gas, band: f64, p1: f64, t1: f64, p2: f64, t2: f64) -> Flow {
        self.prepare(gas, band).flow(p1, t1, p2, t2)
    }
}

/// The state-independent part of a flow law. `shape` gives the dimensionless law h(sigma) with
/// G = coefficient * p_u / sqrt(T_u) * h(sigma), outside the linear band.
// The mu-f variant carries its power table (~700 bytes): one per line, built once per stroke
// and read in place, so the size difference costs nothing where it would matter.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
enum Law {
    /// h = sqrt(phi(sigma)). With r = sigma^(1/k) and q = sigma / r = sigma^((k-1)/k):
    /// phi = r^2 (1 - q), so one `powf` per subsonic evaluation.
    MuF {
        k_plus_1: f64,
        inv_2k: f64,
        /// (k-1)/(2k).
        half_e: f64,
        beta: f64,
        h_beta: f64,
        /// sigma^(1/k) and sigma^((k-1)/k) on [beta, 1].
        powers: Powers,
    },
    /// h = psi(sigma).
    Iso {
        b: f64,
        inv_one_minus_b: f64,
        m: f64,
        m_is_half: bool,
    },
}

impl Law {
    /// (h(sigma), h'(sigma), h(sigma) - sigma h'(sigma)) for sigma < 1, outside the band.
    #[inline(always)]
    fn shape(&self, sigma: f64) -> (f64, f64, f64) {
        match *self {
            Law::MuF {
                k_plus_1,
                inv_2k,
                half_e,
                beta,
                h_beta,
                ref powers,
            } => {
                if sigma < beta {
                    (h_beta, 0.0, h_beta)
                } else {
                    let (r, q) = powers.eval(sigma);
                    let w = (1.0 - q).sqrt();
                    // phi' = (r/k)(2/q - (k+1)), h' = phi' / (2h), h = r w;
                    // h - sigma h' = (2 phi - sigma phi') / (2h) = r (k-1)/k (2 - q) / (2 w).
                    let h = r * w;
                    let dh = (2.0 / q - k_plus_1) * inv_2k / w;
                    let hu = r * half_e * (2.0 - q) / w;
                    (h, dh, hu)
                }
            }
            Law::Iso {
                b,
                inv_one_minus_b,
                m,
                m_is_half,
            } => {
                if sigma <= b {
                    (1.0, 0.0, 1.0)
                } else {
                    let x = (sigma - b) * inv_one_minus_b;
                    let y = 1.0 - x * x;
                    let psi = if m_is_half { y.sqrt() } else { y.powf(m) };
                    // psi' = m y^(m-1) (-2x) / (1-b).
                    let dpsi = -2.0 * m * x * inv_one_minus_b * psi / y;
                    (psi, dpsi, psi - sigma * dpsi)
                }
            }
        }
    }
}

/// Intervals and series degree of [`Powers`].
const POW_PIECES: usize = 16;
const POW_DEGREE: usize = 9;

/// s^a and s^(1-a) for s in [lo, 1] (a = 1/k; the mu-f law's subsonic branch needs both):
/// on each of `POW_PIECES` equal intervals, (c (1 + d))^a = c^a (1 + d)^a with c its centre and
/// the binomial series of (1 + d)^a to degree `POW_DEGREE` (|d| <= (1 - lo) / (2 K lo), 0.028 for
/// air: truncation ~1e-18), evaluated by Estrin's scheme.
///
/// Ours rather than `powf`: the subsonic flow law is evaluated at most right-hand-side calls,
/// where glibc's `pow` is a long dependency chain the stages wait on (`docs/performance.md`);
/// this is a few multiply-adds deep and also gives s^(1-a) without the division s / s^a.
/// Accurate to a few ulps (tested against `powf` over the whole range).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Powers {
    a: f64,
    lo: f64,
    /// POW_PIECES / (1 - lo).
    scale: f64,
    /// Per interval: centre, 1 / centre, centre^a, centre^(1-a).
    centre: [[f64; 4]; POW_PIECES],
    /// Binomial coefficients of (1 + d)^a and (1 + d)^(1-a).
    ca: [f64; POW_DEGREE + 1],
    cb: [f64; POW_DEGREE + 1],
}

impl Powers {
    /// The table for (a, lo), from a per-thread memo of the last one built: every plant of a
    /// gas has the same, and building it costs 32 `powf`.
    fn cached(a: f64, lo: f64) -> Powers {
        thread_local! {
            static LAST: std::cell::Cell<Option<Powers>> = const { std::cell::Cell::new(None) };
        }
        LAST.with(|last| match last.get() {
            Some(p) if p.a.to_bits() == a.to_bits() && p.lo.to_bits() == lo.to_bits() => p,
            _ => {
                let p = Powers::new(a, lo);
                last.set(Some(p));
                p
            }
        })
    }

    fn new(a: f64, lo: f64) -> Powers {
        let width = (1.0 - lo) / POW_PIECES as f64;
        let centre = std::array::from_fn(|i| {
            let c = lo + (i as f64 + 0.5) * width;
            [c, 1.0 / c, c.powf(a), c.powf(1.0 - a)]
        });
        let binomial = |b: f64| {
            let mut c = [0.0; POW_DEGREE + 1];
            c[0] = 1.0;
            for n in 1..=POW_DEGREE {
                c[n] = c[n - 1] * (b - (n - 1) as f64) / n as f64;
            }
            c
        };
        Powers {
            a,
            lo,
            scale: POW_PIECES as f64 / (1.0 - lo),
            centre,
            ca: binomial(a),
            cb: binomial(1.0 - a),
        }
    }

    /// (s^a, s^(1-a)) for lo <= s <= 1.
    #[inline(always)]
    fn eval(&self, s: f64) -> (f64, f64) {
        // `as` saturates, and a NaN becomes 0: the index is always in range.
        let i = (((s - self.lo) * self.scale) as usize).min(POW_PIECES - 1);
        let [c, inv_c, c_a, c_b] = self.centre[i];
        let d = (s - c) * inv_c;
        let (d2, d4) = (d * d, d * d * (d * d));
        (
            c_a * Self::series(&self.ca, d, d2, d4),
            c_b * Self::series(&self.cb, d, d2, d4),
        )
    }

    /// Estrin's scheme for the degree-9 series at d (with d^2, d^4).
    #[inline(always)]
    fn series(k: &[f64; POW_DEGREE + 1], d: f64, d2: f64, d4: f64) -> f64 {
        let p01 = k[0] + k[1] * d;
        let p23 = k[2] + k[3] * d;
        let p45 = k[4] + k[5] * d;
        let p67 = k[6] + k[7] * d;
        let p89 = k[8] + k[9] * d;
        (p01 + d2 * p23) + d4 * ((p45 + d2 * p67) + d4 * p89)
    }
}

/// An [`Orifice`] with its gas and linear band folded into constants, for the hot loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreparedOrifice {
    /// G = coefficient * p_u / sqrt(T_u) * h(sigma): mu f sqrt(2k/((k-1)R)) or C rho_0 sqrt(T_0).
    coefficient: f64,
    band: f64,
    /// h(1 - band) / band: in the band G = coefficient * edge_slope * (p_u - p_d) / sqrt(T_u).
    edge_slope: f64,
    law: Law,
}

impl PreparedOrifice {
    /// The linear band width this orifice was prepared with.
    pub fn band(&self) -> f64 {
        self.band
    }

    /// Mass flow from side 1 to side 2 (pressures absolute Pa, temperatures K), kg/s, with
    /// dg/dp1, dg/dp2, dg/dt1, dg/dt2.
    ///
    /// The flow runs from the higher pressure to the lower and takes the upstream temperature:
    /// g > 0 when p1 > p2, g < 0 when p2 > p1 (the derivative with respect to the downstream
    /// temperature is then zero), g = 0 when p1 = p2 (side 1 counts as upstream there, so the
    /// pressure derivatives are the band's finite slope at T1). No flow when both pressures are
    /// <= 0. The derivatives are exact for the piecewise formula; they are continuous where it is
    /// C1 (everywhere except the band edge, and p1 = p2 when T1 != T2).
    #[inline(always)]
    pub fn flow(&self, p1: f64, t1: f64, p2: f64, t2: f64) -> Flow {
        if p1 >= p2 {
            let (g, du, dd, dt) = self.forward(p1, t1, p2);
            Flow {
                g,
                dg_dp1: du,
                dg_dp2: dd,
                dg_dt1: dt,
                dg_dt2: 0.0,
            }
        } else {
            let (g, du, dd, dt) = self.forward(p2, t2, p1);
            Flow {
                g: -g,
                dg_dp1: -dd,
                dg_dp2: -du,
                dg_dt1: 0.0,
                dg_dt2: -dt,
            }
        }
    }

    /// (G, dG/dp_u, dG/dp_d, dG/dT_u) for p_u >= p_d.
    #[inline(always)]
    fn forward(&self, pu: f64, tu: f64, pd: f64) -> (f64, f64, f64, f64) {
        if pu <= 0.0 {
            return (0.0, 0.0, 0.0, 0.0);
        }
        let a = self.coefficient / tu.sqrt();
        let diff = pu - pd;
        let (g, du, dd) = if diff < self.band * pu {
            // 1 - sigma < band: the straight line through the band edge and zero at sigma = 1.
            let s = a * self.edge_slope;
            (s * diff, s, -s)
        } else {
            let (h, dh, hu) = self.law.shape(pd / pu);
            (a * pu * h, a * hu, a * dh)
        };
        (g, du, dd, -0.5 * g / tu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BAND: f64 = 1e-3;
    const T_REF: f64 = 293.15;

    fn gas() -> Gas {
        Gas::default()
    }

    /// Table 1's piston-side line.
    fn muf() -> Orifice {
        Orifice::MuF {
            area_m2: 7.85e-5,
            flow_coefficient: 0.24,
        }
    }

    /// A catalogue-style ISO 6358 valve, b away from beta.
    fn iso() -> Orifice {
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa: 4.0e-8,
            critical_ratio: 0.3,
            exponent: 0.5,
        }
    }

    /// The general-exponent path (powf instead of sqrt).
    fn iso_m() -> Orifice {
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa: 4.0e-8,
            critical_ratio: 0.3,
            exponent: 0.62,
        }
    }

    /// G at upstream (pu, tu) and pressure ratio sigma, forward direction.
    fn g_at(p: &PreparedOrifice, pu: f64, tu: f64, sigma: f64) -> f64 {
        p.flow(pu, tu, sigma * pu, 310.0).g
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs())
    }

    #[test]
    fn muf_is_continuous_with_continuous_slope_at_beta() {
        let p = muf().prepare(&gas(), BAND);
        let beta = critical_ratio(&gas());
        assert!((beta - 0.528).abs() < 1e-3, "beta = {beta}");
        let (pu, tu) = (6.3e5, T_REF);
        let g0 = g_at(&p, pu, tu, beta);
        // G: no jump across beta.
        let gl = g_at(&p, pu, tu, beta - 1e-12);
        let gr = g_at(&p, pu, tu, beta + 1e-12);
        assert!(rel(gl, gr) < 1e-10, "jump at beta: {gl} vs {gr}");
        assert!(rel(gl, g0) < 1e-10 && rel(gr, g0) < 1e-10);
        // The choked side is flat.
        assert_eq!(g_at(&p, pu, tu, 0.1), gl);
        // dG/dsigma: one-sided slopes on both sides agree (both ~0, since phi'(beta) = 0). A
        // misplaced beta would leave a slope of order h'' * error on the subsonic side.
        let d = 1e-6;
        let left = (g0 - g_at(&p, pu, tu, beta - d)) / d;
        let right = (g_at(&p, pu, tu, beta + d) - g0) / d;
        assert!(
            (right - left).abs() < 1e-4 * g0,
            "slope jump at beta: left {left}, right {right}, G {g0}"
        );
        // ... while the slope further into the subsonic range is not small, so the check can fail.
        let away =
            (g_at(&p, pu, tu, beta + 0.05 + d) - g_at(&p, pu, tu, beta + 0.05 - d)) / (2.0 * d);
        assert!(away.abs() > 1e-2 * g0, "slope at beta + 0.05: {away}");
        // The analytic dg/dp2 just above beta tends to the choked side's zero.
        let f = p.flow(pu, tu, (beta + 1e-9) * pu, tu);
        assert!(
            f.dg_dp2.abs() < 1e-6 * f.dg_dp1,
            "dg/dp2 at beta+: {}",
            f.dg_dp2
        );
    }

    #[test]
    fn iso_is_continuous_at_b() {
        for o in [iso(), iso_m()] {
            let p = o.prepare(&gas(), BAND);
            let (pu, tu) = (6.3e5, T_REF);
            let gl = g_at(&p, pu, tu, 0.3 - 1e-12);
            let gr = g_at(&p, pu, tu, 0.3 + 1e-12);
            assert!(rel(gl, gr) < 1e-10, "{o:?}: jump at b: {gl} vs {gr}");
            assert_eq!(g_at(&p, pu, tu, 0.05), gl);
            assert!(g_at(&p, pu, tu, 0.6) < 0.99 * gl);
        }
    }

    #[test]
    fn continuous_at_band_edge_and_linear_inside() {
        for o in [muf(), iso(), iso_m(), matched_iso(7.85e-5, 0.35, &gas())] {
            let p = o.prepare(&gas(), BAND);
            let (pu, tu) = (4.0e5, 300.0);
            let edge = 1.0 - BAND;
            let below = p.flow(pu, tu, pu * (edge - 1e-11), tu).g;
            let above = p.flow(pu, tu, pu * (edge + 1e-11), tu).g;
            assert!(below > 0.0);
            assert!(
                rel(below, above) < 1e-7,
                "{o:?}: band edge {below} vs {above}"
            );
            // Inside: the straight line to zero at sigma = 1.
            let mid = p.flow(pu, tu, pu * (1.0 - 0.5 * BAND), tu).g;
            assert!(
                rel(mid, 0.5 * below) < 1e-7,
                "{o:?}: mid-band {mid} vs {below}"
            );
            let quarter = p.flow(pu, tu, pu * (1.0 - 0.25 * BAND), tu).g;
            assert!(rel(quarter, 0.25 * below) < 1e-7);
        }
    }

    #[test]
    fn reverses_with_swapped_sides_and_uses_upstream_temperature() {
        for o in [muf(), iso(), iso_m()] {
            let p = o.prepare(&gas(), BAND);
            for &(pa, pb) in &[(6.3e5, 1.0e5), (3.0e5, 2.5e5), (2.0e5, 1.9999e5)] {
                let (ta, tb) = (330.0, 260.0);
                let f = p.flow(pa, ta, pb, tb);
                let r = p.flow(pb, tb, pa, ta);
                assert!(f.g > 0.0 && r.g < 0.0);
                assert_eq!(r.g, -f.g);
                assert_eq!(r.dg_dp1, -f.dg_dp2);
                assert_eq!(r.dg_dp2, -f.dg_dp1);
                assert_eq!(r.dg_dt1, -f.dg_dt2);
                assert_eq!(r.dg_dt2, -f.dg_dt1);
                // Side 2 is upstream in r: its temperature alone matters.
                assert_eq!(r.dg_dt1, 0.0);
                assert_eq!(p.flow(pb, 500.0, pa, ta).g, r.g);
                let hot = p.flow(pb, tb, pa, 4.0 * ta).g;
                assert!(rel(hot, 0.5 * r.g) < 1e-14, "G ~ 1/sqrt(T_u)");
                // Forward: side 1's temperature.
                assert_eq!(f.dg_dt2, 0.0);
                assert_eq!(p.flow(pa, ta, pb, 500.0).g, f.g);
            }
        }
    }

    #[test]
    fn zero_at_equal_pressures_with_finite_slope() {
        for o in [muf(), iso(), iso_m()] {
            let p = o.prepare(&gas(), BAND);
            for &(pr, t1, t2) in &[(1.0e5, 293.15, 293.15), (5.0e5, 350.0, 280.0)] {
                let f = p.flow(pr, t1, pr, t2);
                assert_eq!(f.g, 0.0);
                for d in [f.dg_dp1, f.dg_dp2, f.dg_dt1, f.dg_dt2] {
                    assert!(d.is_finite());
                }
                assert!(f.dg_dp1 > 0.0 && f.dg_dp2 == -f.dg_dp1);
                assert_eq!(f.dg_dt1, 0.0);
                // The slope there is the band's line: a small difference gives slope * dp.
                let dp = 1e-5 * pr;
                let g = p.flow(pr, t1, pr - dp, t2).g;
                assert!(rel(g, f.dg_dp1 * dp) < 1e-12, "{g} vs {}", f.dg_dp1 * dp);
            }
        }
        // No pressure at all: no flow, no NaN.
        let f = muf().prepare(&gas(), BAND).flow(0.0, 293.15, 0.0, 293.15);
        assert_eq!(f, Flow::default());
    }

    #[test]
    fn matched_iso_agrees_choked_and_within_a_few_percent_subsonic() {
        let g = gas();
        let m = muf().prepare(&g, BAND);
        let i = matched_iso(7.85e-5, 0.24, &g).prepare(&g, BAND);
        let beta = critical_ratio(&g);
        // Choked: equal, at any upstream state (the match is temperature-independent).
        for &(pu, tu) in &[(6.3e5, 293.15), (2.0e5, 250.0), (1.0e6, 400.0)] {
            for &s in &[0.0, 0.1, 0.3, 0.5, beta - 1e-9] {
                let (gm, gi) = (g_at(&m, pu, tu, s), g_at(&i, pu, tu, s));
                assert!(rel(gm, gi) < 1e-12, "choked at sigma {s}: {gm} vs {gi}");
            }
        }
        // Subsonic, band included: ISO's ellipse stays close to the mu-f law.
        let (pu, tu) = (6.3e5, 293.15);
        let (mut worst, mut at) = (0.0_f64, 0.0);
        let (mut worst_below_band, mut at_below_band) = (0.0_f64, 0.0);
        let n = 20_000;
        for j in 0..n {
            let s = beta + (1.0 - beta) * j as f64 / n as f64;
            let (gm, gi) = (g_at(&m, pu, tu, s), g_at(&i, pu, tu, s));
            let d = (gi - gm).abs() / gm;
            if d > worst {
                (worst, at) = (d, s);
            }
            if s < 1.0 - BAND && d > worst_below_band {
                (worst_below_band, at_below_band) = (d, s);
            }
        }
        println!(
            "max |G_iso - G_muf| / G_muf, subsonic: {worst:.4e} at sigma = {at:.4}; \
             below the band: {worst_below_band:.4e} at sigma = {at_below_band:.4}"
        );
        // Measured: ISO is low by a difference growing monotonically from 0 at beta (2.3e-5 at
        // 0.55, 1.7e-3 at 0.8) to 3.03e-3 at the band edge, constant across the band.
        assert!(worst > 1e-4, "the laws differ in subsonic flow: {worst}");
        assert!(
            worst < 0.01,
            "matched ISO vs mu-f subsonic difference {worst} at {at}"
        );
    }

    /// Central differences, relative step 1e-6, against every analytic partial.
    fn check_derivatives(o: Orifice, sigmas: &[f64]) {
        let p = o.prepare(&gas(), BAND);
        let pu = 5.0e5;
        let (tu, td) = (320.0, 275.0);
        for &s in sigmas {
            // Forward (side 1 upstream) and reverse (side 2 upstream).
            let states = [(pu, tu, s * pu, td), (s * pu, td, pu, tu)];
            for &(p1, t1, p2, t2) in &states {
                let f = p.flow(p1, t1, p2, t2);
                let x = [p1, p2, t1, t2];
                let eval = |x: [f64; 4]| p.flow(x[0], x[2], x[1], x[3]).g;
                let analytic = [f.dg_dp1, f.dg_dp2, f.dg_dt1, f.dg_dt2];
                for (v, &an) in analytic.iter().enumerate() {
                    // Pressure steps relative to the higher pressure (the downstream one may be 0).
                    let h = if v < 2 {
                        1e-6 * p1.max(p2)
                    } else {
                        1e-6 * x[v]
                    };
                    let (mut xp, mut xm) = (x, x);
                    xp[v] += h;
                    xm[v] -= h;
                    let fd = (eval(xp) - eval(xm)) / (2.0 * h);
                    // Relative where the partial is nonzero; where it is exactly zero (choked
                    // dg/dp_d, downstream temperature) the difference must vanish on the
                    // partial's natural scale.
                    let ok = if an == 0.0 {
                        let scale = if v < 2 {
                            f.dg_dp1.abs() + f.dg_dp2.abs()
                        } else {
                            f.g.abs() / tu
                        };
                        fd.abs() <= 1e-9 * scale
                    } else {
                        (fd - an).abs() <= 1e-6 * an.abs()
                    };
                    assert!(
                        ok,
                        "{o:?}: sigma {s}, state {:?}, partial {v}: analytic {an}, fd {fd}",
                        (p1, t1, p2, t2)
                    );
                }
            }
        }
    }

    #[test]
    fn analytic_derivatives_match_finite_differences() {
        // choked | subsonic | band (edge at 0.999)
        let muf_grid = [
            0.0, 0.1, 0.3, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 0.997, 0.9985, 0.9993,
            0.99995,
        ];
        check_derivatives(muf(), &muf_grid);
        let iso_grid = [
            0.0, 0.1, 0.25, 0.35, 0.5, 0.7, 0.9, 0.99, 0.997, 0.9985, 0.9993, 0.99995,
        ];
        check_derivatives(iso(), &iso_grid);
        check_derivatives(iso_m(), &iso_grid);
        check_derivatives(matched_iso(7.85e-5, 0.35, &gas()), &muf_grid);
    }

    #[test]
    fn choked_muf_known_value() {
        let g = gas();
        let (k, r) = (g.adiabatic_index, g.gas_constant_j_kg_k);
        let (mu, f, pu, tu) = (0.24, 7.85e-5, 6.3e5, 293.15);
        // Textbook choked flow, independent of phi and beta.
        let expected = mu
            * f
            * pu
            * (k / (r * tu)).sqrt()
            * (2.0 / (k + 1.0)).powf((k + 1.0) / (2.0 * (k - 1.0)));
        // By hand: mu f p_u = 11.869 N, sqrt(k/(R T)) = 4.0789e-3 s/m, (2/(k+1))^3 = 0.5787.
        assert!((expected - 0.02802).abs() < 1e-5, "hand value {expected}");
        let got = muf().flow(&g, BAND, pu, tu, 1.0e5, 293.15);
        assert!(rel(got.g, expected) < 1e-12, "{} vs {expected}", got.g);
        // The prepared form gives the identical number.
        assert_eq!(muf().prepare(&g, BAND).flow(pu, tu, 1.0e5, 293.15), got);
    }

    #[test]
    fn anr_reference() {
        let rho = gas().anr_density();
        assert!(rel(rho, 1.0e5 / (287.05 * 293.15)) < 1e-15);
        assert!((rho - 1.188).abs() < 1e-3, "rho_ANR = {rho}");
    }

    /// The piecewise series agrees with `powf` to a few ulps over [beta, 1], for air and for
    /// other adiabatic indices.
    #[test]
    fn powers_match_powf() {
        for k in [1.4, 1.3, 1.667, 1.1] {
            let g = Gas {
                adiabatic_index: k,
                ..Gas::default()
            };
            let lo = critical_ratio(&g);
            let p = Powers::new(1.0 / k, lo);
            let n = 100_000;
            let mut worst: f64 = 0.0;
            for j in 0..=n {
                let s = lo + (1.0 - lo) * j as f64 / n as f64;
                let (r, q) = p.eval(s);
                worst = worst
                    .max(rel(r, s.powf(1.0 / k)))
                    .max(rel(q, s.powf(1.0 - 1.0 / k)));
            }
            assert!(worst < 1e-15, "k {k}: worst relative error {worst:e}");
        }
    }
}
