//! A drawn machine written as its config: the plant's tables, each key with a comment that says
//! where its value comes from (SEED: drawn, RULE OF THUMB: derived), and the reference design.

use recovol_model::units::STANDARD_GRAVITY;

use super::*;

/// A comment wrapped to 99 columns.
pub(super) fn comment(out: &mut String, text: &str) {
    let mut line = String::from("#");
    for word in text.split_whitespace() {
        if line.len() + 1 + word.len() > 99 && line.len() > 1 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("#");
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push('\n');
}

pub(super) fn kv(out: &mut String, key: &str, value: &str) {
    out.push_str(key);
    out.push_str(" = ");
    out.push_str(value);
    out.push('\n');
}

/// The plant and the reference design as TOML (everything but `[design]`).
pub(super) fn plant_text(d: &Draft) -> String {
    let mut t = String::new();
    plant_header(&mut t, d);
    plant_machine(&mut t, d);
    plant_cylinder(&mut t, d);
    plant_supply(&mut t, d);
    plant_recovery(&mut t, d);
    t
}

/// The header comment: which machine of which catalogue, and how it was drawn.
pub(super) fn plant_header(t: &mut String, d: &Draft) {
    let s = &d.size;
    let port = &s.port;
    comment(
        t,
        &format!(
            "Machine {} of the recovol catalogue of seed {} (`recovol catalogue generate --seed \
             {}`; machine {} is the same in a catalogue of any size{}).",
            d.index,
            d.seed,
            d.seed,
            d.index,
            if d.draws > 1 {
                format!(
                    "; drawn {} times: the reference design of the earlier draws did not stop \
                     inside the stroke, get home or settle to a steady cycle",
                    d.draws
                )
            } else {
                String::new()
            }
        ),
    );
    comment(
        t,
        &format!(
            "{} cylinder, {} mm bore, {} mm rod, {} mm stroke, {} ports, on {} bar gauge, \
             moving {} kg guided on {}.",
            s.series,
            s.bore_mm,
            s.rod_mm,
            num(d.stroke_mm),
            port.thread,
            num(d.supply_barg),
            num(d.mass_kg),
            GUIDES[d.guide].what
        ),
    );
    t.push_str("#\n");
    comment(
        t,
        "Not a measured machine: a plausible one for the nightly regression. Each value says \
         where it comes from: ISO (the standard's size), RULE OF THUMB (a sizing rule, with what \
         it gives), SEED (a draw of the seeded generator within the range it names; rounded to \
         2 significant digits), REFERENCE (the reference design, simulated to its periodic \
         steady cycle when the catalogue was generated).",
    );
}

/// `[machine]`: the drawn size's mass, its friction and its load.
pub(super) fn plant_machine(t: &mut String, d: &Draft) {
    let s = &d.size;
    t.push_str("\n[machine]\n");
    comment(
        t,
        &format!(
            "RULE OF THUMB: a horizontal axis is sized so that the moving mass weighs {}-{} % of \
             the thrust at the supply pressure (load ratio m g / F); F = {} bar gauge x {} cm2 = \
             {} N. SEED: load ratio {}.",
            num(LOAD_RATIO.0 * 100.0),
            num(LOAD_RATIO.1 * 100.0),
            num(d.supply_barg),
            num(round_sig(d.piston_area_m2() * 1e4, 4)),
            num(round_sig(d.thrust_n(), 4)),
            num(d.load_ratio)
        ),
    );
    kv(t, "mass", &q(d.mass_kg, "kg"));
    let g = &GUIDES[d.guide];
    comment(
        t,
        &format!(
            "RULE OF THUMB: piston and rod seals take {}-{} N per mm of bore circumference \
             (SEED: {} N/mm x pi x {} mm = {} N), the guide, {}, mu = {}-{} times the weight \
             (SEED: mu = {}: {} N).",
            num(SEAL_N_PER_MM.0),
            num(SEAL_N_PER_MM.1),
            num(d.seal_n_per_mm),
            s.bore_mm,
            num(round_sig(
                d.seal_n_per_mm * std::f64::consts::PI * f64::from(s.bore_mm),
                3
            )),
            g.what,
            num(g.mu_lo),
            num(g.mu_hi),
            num(d.mu),
            num(round_sig(d.mu * d.mass_kg * STANDARD_GRAVITY, 3))
        ),
    );
    kv(t, "dry_friction", &q(d.dry_n, "N"));
    comment(
        t,
        &format!(
            "RULE OF THUMB: lubricated seals and guide at about 1 m/s add {}-{} times the dry \
             friction again: k_v = tau x P0, SEED: tau = {} s/m.",
            num(VISCOUS_S_PER_M.0),
            num(VISCOUS_S_PER_M.1),
            num(d.viscous_s_per_m)
        ),
    );
    kv(t, "viscous_friction", &q(d.viscous_n_s_m, "N s/m"));
    comment(t, "Positions are measured from the piston's start.");
    kv(t, "coordinate_offset", "\"0 m\"");
}

/// `[cylinder]`: the drawn size's bore, rod, stroke and dead volumes.
pub(super) fn plant_cylinder(t: &mut String, d: &Draft) {
    let s = &d.size;
    let port = &s.port;
    t.push_str("\n[cylinder]\n");
    comment(
        t,
        &format!(
            "ISO ({}): for a bore of {} mm, a rod of {} mm and {} ports.",
            s.series, s.bore_mm, s.rod_mm, port.thread
        ),
    );
    kv(t, "bore", &q(f64::from(s.bore_mm), "mm"));
    kv(t, "rod", &q(f64::from(s.rod_mm), "mm"));
    comment(
        t,
        &format!(
            "ISO: a standard stroke ({}); SEED: one of {} mm for this bore.",
            if s.series == "ISO 6432" {
                "ISO 6432's preferred strokes"
            } else {
                "ISO 4393's preferred strokes"
            },
            s.strokes_mm
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    );
    kv(t, "stroke", &q(d.stroke_mm, "mm"));
    let tube = |m: f64| round_sig(m * d.tube_cm3_per_m(), 3);
    comment(
        t,
        &format!(
            "RULE OF THUMB, from the geometry: the end cap and cushion, {}-{} mm of bore (SEED: \
             {} mm, {} cm3), the tube from the valve, {}x{} mm, {}-{} m long (SEED: {} m, {} \
             cm3), and the two {} push-in fittings ({} cm3).",
            num(CAP_MM.0),
            num(CAP_MM.1),
            num(d.cap_work_mm),
            num(round_sig(
                d.cap_work_mm * 1e-3 * d.piston_area_m2() * 1e6,
                3
            )),
            num(port.tube_od_mm),
            num(port.tube_id_mm),
            num(TUBE_M.0),
            num(TUBE_M.1),
            num(d.tube_work_m),
            num(tube(d.tube_work_m)),
            port.thread,
            num(port.fittings_cm3)
        ),
    );
    kv(t, "dead_volume_work", &q(d.dead_work_cm3, "cm3"));
    comment(
        t,
        &format!(
            "The same on the rod side: the cap, {} mm of the annulus (SEED: {} cm3), {} m of tube \
             (SEED: within 10 % of the piston side's: {} cm3), the fittings.",
            num(d.cap_exhaust_mm),
            num(round_sig(
                d.cap_exhaust_mm * 1e-3 * d.annulus_area_m2() * 1e6,
                3
            )),
            num(d.tube_exhaust_m),
            num(tube(d.tube_exhaust_m))
        ),
    );
    kv(t, "dead_volume_exhaust", &q(d.dead_exhaust_cm3, "cm3"));
    comment(
        t,
        &format!(
            "rated_pressure: the default, \"10 barg\", what {} cylinders are rated for.",
            s.series
        ),
    );
}

/// `[supply]`, `[ambient]` and the two lines: the port's tubes and conductances.
pub(super) fn plant_supply(t: &mut String, d: &Draft) {
    let s = &d.size;
    let port = &s.port;
    t.push_str("\n[supply]\n");
    comment(
        t,
        &format!(
            "SEED: a ring main regulated at {}-{} bar gauge, in 0.5 bar steps.",
            num(SUPPLY_BARG.0),
            num(SUPPLY_BARG.1)
        ),
    );
    kv(t, "pressure", &q(d.supply_barg, "barg"));

    t.push_str("\n[ambient]\n");
    comment(t, "Standard atmosphere and a 20 degC workshop.");
    kv(t, "pressure", "\"101325 Pa\"");
    kv(t, "temperature", "\"293.15 K\"");

    t.push_str("\n[lines.supply]\n");
    comment(
        t,
        &format!(
            "RULE OF THUMB: a {} valve with its tube and fittings has, as one line, an ISO 6358 \
             sonic conductance C of {}-{} dm3/(s bar) and a critical ratio b of {}-{} (SEED); \
             the subsonic exponent is the default, 0.5.",
            port.thread,
            num(port.c_lo),
            num(port.c_hi),
            num(CRITICAL_RATIO.0),
            num(CRITICAL_RATIO.1)
        ),
    );
    kv(t, "sonic_conductance", &q(d.c_supply, "dm3/(s*bar)"));
    kv(t, "critical_ratio", &num(d.b_supply));

    t.push_str("\n[lines.exhaust]\n");
    comment(
        t,
        &format!(
            "The same valve's exhaust through a silencer: SEED: {} times the supply line's C \
             ({}-{}), b up to 0.05 lower.",
            num(d.exhaust_fraction),
            num(EXHAUST_C_FRACTION.0),
            num(EXHAUST_C_FRACTION.1)
        ),
    );
    kv(t, "sonic_conductance", &q(d.c_exhaust, "dm3/(s*bar)"));
    kv(t, "critical_ratio", &num(d.b_exhaust));
    t.push('\n');
    comment(
        t,
        "[lines.recovery] is left out: line 3 is the rod-side port, the exhaust line's values.",
    );
}

/// `[recovery]` and `[cycle]`: the reference design's recovery volume, its switch and the dwells.
pub(super) fn plant_recovery(t: &mut String, d: &Draft) {
    t.push_str("\n[recovery]\n");
    let adjusted = if d.adjustments.is_empty() {
        String::new()
    } else {
        format!(" (then {})", d.adjustments.join("; then "))
    };
    comment(
        t,
        &format!(
            "REFERENCE: the design the target and the limits were taken from: the volume near the \
             geometric mean of the design bounds, the switch at SEED {} of the stroke{}. `recovol \
             cycle` of this file stops at design.target_x.",
            num(d.switch_fraction),
            adjusted
        ),
    );
    kv(t, "volume", &q(d.ref_volume_cm3, "cm3"));
    kv(t, "switch_at", &q(d.ref_switch_mm, "mm"));
    if d.supply_precharge {
        comment(
            t,
            "SEED (1 machine in 4): a 2/2 valve tops the volume up from the supply before each \
             stroke; the reference precharge is halfway between the ambient and the supply.",
        );
        kv(t, "precharge", &q(d.precharge_kpa, "kPa"));
        kv(t, "precharge_source", "\"supply\"");
    } else {
        comment(
            t,
            "The volume keeps what the previous braking left (3 machines in 4): the precharge only \
             starts the cycle iteration.",
        );
        kv(t, "precharge", &q(d.precharge_kpa, "kPa"));
        kv(t, "precharge_source", "\"recovered\"");
    }

    t.push_str("\n[cycle]\n");
    comment(
        t,
        &format!(
            "SEED: the dwell at the stop one of {} s (the machine's work there).",
            DWELL_STOP_S.map(num).join(", ")
        ),
    );
    kv(t, "dwell_stop", &q(d.dwell_stop_s, "s"));
    comment(
        t,
        &format!(
            "SEED: the dwell at home one of {} s ({}), but RULE OF THUMB: at least the time the \
             exhaust line, choked, takes to fill the rod side at home (F_R s + V02 = {} cm3) from \
             the ambient to the supply, (1 - p_B/p_M) V_E / (C p0) = {} s, rounded up to 0.1 s: \
             a machine that starts sooner alternates between two cycles and never settles.",
            DWELL_HOME_S.map(num).join(", "),
            num(d.dwell_home_drawn_s),
            num(round_sig(d.rod_side_at_home_m3() * 1e6, 4)),
            num(d.fill_time_s)
        ),
    );
    kv(t, "dwell_home", &q(d.dwell_home_s, "s"));
}

/// The `[design]` section from the reference's figures.
pub(super) fn design_text(d: &Draft, r: &Reference) -> (String, Limits) {
    let target_mm = round_to(r.x_stop_m * 1e3, 1.0);
    let limits = Limits {
        stroke_time_s: ceil_sig(r.stroke_time_s * d.stroke_time_margin, 2),
        peak_deceleration_g: ceil_sig(
            r.peak_deceleration_m_s2 * d.deceleration_margin / STANDARD_GRAVITY,
            2,
        ),
        cycle_time_s: ceil_sig(r.cycle_time_s * d.cycle_time_margin, 2),
    };
    let supply_kpa = round_sig((AMBIENT_PA + d.supply_barg * 1e5) * 1e-3, 6);
    let mut t = String::new();
    t.push_str("\n[design]\n");
    comment(
        &mut t,
        &format!(
            "REFERENCE: the steady stop of the design in [recovery], {} mm after {} cycles, to the \
             nearest mm.",
            num(round_sig(r.x_stop_m * 1e3, 5)),
            r.cycles
        ),
    );
    kv(&mut t, "target_x", &q(target_mm, "mm"));
    comment(
        &mut t,
        &format!(
            "SEED: one of {} mm, what the station's locating takes up.",
            TOLERANCE_MM.map(num).join(", ")
        ),
    );
    kv(&mut t, "tolerance", &q(d.tolerance_mm, "mm"));
    comment(&mut t, "From the ambient to the supply pressure.");
    kv(
        &mut t,
        "precharge",
        &format!("[\"101.325 kPa\", {}]", q(supply_kpa, "kPa")),
    );
    comment(
        &mut t,
        &format!(
            "RULE OF THUMB: from a fitting-sized volume, {} % of the rod side's swept volume F_R s \
             = {} cm3, to a reservoir of SEED {}-{} times it ({}).",
            num(VOLUME_LO_FRACTION * 100.0),
            num(round_sig(d.swept_exhaust_cm3(), 4)),
            num(VOLUME_HI_FRACTION.0),
            num(VOLUME_HI_FRACTION.1),
            num(d.volume_hi_fraction)
        ),
    );
    kv(
        &mut t,
        "volume",
        &format!(
            "[{}, {}]",
            q(d.volume_lo_cm3, "cm3"),
            q(d.volume_hi_cm3, "cm3")
        ),
    );
    comment(
        &mut t,
        "From 2 % of the stroke (at least 5 mm, once the table moves) to 60 % of it.",
    );
    kv(
        &mut t,
        "switch_at",
        &format!("[{}, {}]", q(d.switch_lo_mm, "mm"), q(d.switch_hi_mm, "mm")),
    );
    t.push_str("\n[design.limits]\n");
    comment(
        &mut t,
        &format!(
            "ISO ({}): the cylinders are rated 10 bar gauge.",
            d.size.series
        ),
    );
    kv(&mut t, "peak_pressure", &q(RATED_BARG, "barg"));
    comment(
        &mut t,
        &format!(
            "REFERENCE x SEED: the reference design's steady stroke takes {} s; the machine allows \
             {}-{} times that ({}), rounded up.",
            num(round_sig(r.stroke_time_s, 4)),
            num(STROKE_TIME_MARGIN.0),
            num(STROKE_TIME_MARGIN.1),
            num(d.stroke_time_margin)
        ),
    );
    kv(&mut t, "stroke_time", &q(limits.stroke_time_s, "s"));
    comment(
        &mut t,
        &format!(
            "REFERENCE x SEED: it decelerates at {} g at most; the load takes {}-{} times that \
             ({}), rounded up.",
            num(round_sig(r.peak_deceleration_m_s2 / STANDARD_GRAVITY, 3)),
            num(DECELERATION_MARGIN.0),
            num(DECELERATION_MARGIN.1),
            num(d.deceleration_margin)
        ),
    );
    kv(
        &mut t,
        "peak_deceleration",
        &q(limits.peak_deceleration_g, "g"),
    );
    comment(
        &mut t,
        &format!(
            "REFERENCE x SEED: its steady cycle (out, dwells, back) takes {} s; the machine's \
             rhythm allows {}-{} times that ({}), rounded up.",
            num(round_sig(r.cycle_time_s, 4)),
            num(CYCLE_TIME_MARGIN.0),
            num(CYCLE_TIME_MARGIN.1),
            num(d.cycle_time_margin)
        ),
    );
    kv(&mut t, "cycle_time", &q(limits.cycle_time_s, "s"));
    (t, limits)
}
