//! The air a stroke or a cycle draws and the conventional cylinder's to compare it with
//! (docs/model.md "Air drawn" and "The cycle"): one copy of each formula, for the model, the
//! design optimiser and the reports.

use crate::params::{Gas, Params, PrechargeSource};
use crate::plant::{Plant, CORE};

/// A mass of air as free air at the ISO 8778 reference state, normal litres (`free_air_nl`).
pub fn free_air_nl(kg: f64, gas: &Gas) -> f64 {
    kg / gas.anr_density() * 1000.0
}

/// m_pre: the air drawn to precharge the additional volume from the supply, kg (zero for a
/// recovered precharge or one at or below ambient).
pub(crate) fn precharge_air<const N: usize>(params: &Params, plant: &Plant<N>) -> f64 {
    let p_b = plant.ambient_pressure_pa;
    match params.recovery.precharge_source {
        PrechargeSource::Supply if params.recovery.precharge_pa > p_b => {
            plant.ambient_mass_kg(params.recovery.precharge_pa - p_b, plant.volume_a_m3)
        }
        _ => 0.0,
    }
}

/// m_base: the conventional throttled stroke's air over the piston travel `x`, kg (W filled
/// from p_B to p_M).
pub(crate) fn baseline_stroke<const N: usize>(plant: &Plant<N>, x: f64) -> f64 {
    let (p_m, p_b) = (plant.supply_pressure_pa, plant.ambient_pressure_pa);
    (p_m * plant.vol_w(x) - p_b * plant.vol_w(0.0))
        / (plant.gas_constant_j_kg_k * plant.ambient_temperature_k)
}

/// m_base,cycle: the conventional cycle's air over the piston travel `x` (5/2 valve, no brake:
/// W filled from p_B to p_M on the way out, E on the way back), kg.
pub(crate) fn baseline_cycle<const N: usize>(pl: &Plant<N>, x: f64) -> f64 {
    let (p_m, p_b) = (pl.supply_pressure_pa, pl.ambient_pressure_pa);
    (p_m * pl.vol_w(x) - p_b * pl.vol_w(0.0) + p_m * pl.vol_e(0.0) - p_b * pl.vol_e(x))
        / (pl.gas_constant_j_kg_k * pl.ambient_temperature_k)
}

/// m_base of `params` over the piston displacement `x`, kg.
pub fn baseline_stroke_air(params: &Params, x: f64) -> f64 {
    baseline_stroke(&Plant::<CORE>::new(params), x)
}

/// m_base,cycle of `params` over the piston displacement `x`, kg.
pub fn baseline_cycle_air(params: &Params, x: f64) -> f64 {
    baseline_cycle(&Plant::<CORE>::new(params), x)
}

/// The conventional cycle's air over the piston travel `x`, split into its forward fill of W
/// (p_B to p_M: the throttled stroke's baseline m_base) and its return fill of E, kg.
pub fn conventional_parts(params: &Params, x: f64) -> (f64, f64) {
    let pl = Plant::<CORE>::new(params);
    let (p_m, p_b) = (pl.supply_pressure_pa, pl.ambient_pressure_pa);
    let rt = pl.gas_constant_j_kg_k * pl.ambient_temperature_k;
    (
        baseline_stroke(&pl, x),
        (p_m * pl.vol_e(0.0) - p_b * pl.vol_e(x)) / rt,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The conventional cycle's two fills add up to the model's conventional cycle, and the
    /// forward fill is the throttled stroke's baseline.
    #[test]
    fn the_conventional_cycle_splits_into_its_two_fills() {
        let p = crate::testing::reference_params();
        for x in [0.05, 0.3, 0.45] {
            let (fwd, ret) = conventional_parts(&p, x);
            let total = baseline_cycle_air(&p, x);
            assert!((fwd + ret - total).abs() <= 1e-12 * total, "{x}");
            assert_eq!(fwd, baseline_stroke_air(&p, x));
            let fp = p.cylinder.piston_area_m2();
            let v01 = p.cylinder.dead_volume_work_m3;
            let rt = p.gas.gas_constant_j_kg_k * p.ambient.temperature_k;
            let want = (p.supply.pressure_pa * (v01 + fp * x) - p.ambient.pressure_pa * v01) / rt;
            assert!((fwd - want).abs() <= 1e-12 * want, "{fwd} vs {want}");
        }
    }
}
