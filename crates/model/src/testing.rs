//! Test fixtures shared by the crate's tests and by the crates above it: a plant close to the
//! paper's Table 1 machine, built in code so that physics tests do not depend on the config parser.

use crate::params::*;

/// The paper's Table 1 machine with this project's estimates for what it leaves out
/// (rod 12 mm, stroke 0.5 m, friction 60 N and 40 N s/m, switch at 35 mm, precharge 400 kPa).
pub fn reference_params() -> Params {
    let exhaust = Orifice::MuF {
        area_m2: 7.85e-5,
        flow_coefficient: 0.35,
    };
    Params {
        machine: Machine {
            mass_kg: 34.0,
            dry_friction_n: 60.0,
            viscous_friction_n_s_m: 40.0,
            seal_friction: 0.0,
            load_force_n: 0.0,
            coordinate_offset_m: 0.0,
        },
        cylinder: Cylinder {
            bore_m: 0.032,
            rod_m: 0.012,
            stroke_m: 0.5,
            dead_volume_work_m3: 1.71e-4,
            dead_volume_exhaust_m3: 7.56e-5,
            initial_pressure_exhaust_pa: 101_325.0,
            rated_pressure_pa: 1_101_325.0,
            initial_state: InitialState::Configured,
        },
        supply: Reservoir {
            pressure_pa: 630_000.0,
            temperature_k: 293.15,
        },
        ambient: Reservoir {
            pressure_pa: 101_325.0,
            temperature_k: 293.15,
        },
        lines: Lines {
            supply: Orifice::MuF {
                area_m2: 7.85e-5,
                flow_coefficient: 0.24,
            },
            exhaust,
            recovery: exhaust,
        },
        recovery: Recovery {
            volume_m3: 4.2e-5,
            precharge_pa: 400_000.0,
            switch_at_m: 0.035,
            precharge_source: PrechargeSource::Recovered,
            connection: Connection::Orifice,
            valve_delay_s: 0.0,
        },
        gas: Gas::default(),
        heat: None,
        solver: Solver::default(),
        cycle: Cycle::default(),
        design: None,
        economics: None,
        calibration: None,
    }
}
