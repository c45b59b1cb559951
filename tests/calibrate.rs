//! `recovol calibrate` and `recovol adequacy` end to end: hand-computed statistics, bad data,
//! and the reference calibration on the paper's Table 2.

use std::path::{Path, PathBuf};

use serde_json::Value;
use sha2::Digest;

use crate::support::{f, json_of, run, REFERENCE};

const TABLE2: &str = "data/table2-calibration.csv";
const REFERENCE_FIT: &str =
    "machine.dry_friction,machine.viscous_friction,recovery.switch_at,cylinder.stroke";

/// Exit 2, an error naming every fragment, nothing on stdout.
fn fails_naming(args: &[&str], fragments: &[&str]) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(out.stdout.is_empty(), "stdout: {:?}", out.stdout);
    assert!(!err.contains("panicked"), "{err}");
    for f in fragments {
        assert!(err.contains(f), "`{f}` not in: {err}");
    }
    err
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The `[calibration.fit]` a config records.
fn recorded_fit(config: &Path) -> recovol_model::params::Fit {
    let p = recovol_model::config::load(config, &[]).unwrap();
    let cal = p.calibration.expect("a [calibration] table");
    cal.fit.expect("a [calibration.fit] table")
}

/// Table 2's rows as (replicates, theory), read from the file with a plain split.
fn table2_rows() -> Vec<([f64; 3], f64)> {
    let text = std::fs::read_to_string(TABLE2).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|c| c.trim().parse().unwrap()).collect();
            ([v[2], v[3], v[4]], v[5])
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol * b.abs().max(1e-300), "{a} vs {b}");
}

/// The small table of `adequacy.rs`'s unit test, by hand:
/// rows [1, 2, 3], [2, 4, 6], [3, 3, 6], model [2.5, 4, 3], D = 1:
/// G = 4 / (1 + 4 + 3) = 0.5; G_crit = x / (x + 2) with x = 2 (sqrt 60 - 1) (F(2, 4) at
/// 0.05 / 3); s_y^2 = 16 / 6; s_ad^2 = 3 * 1.25 / 2 = 1.875; F = 0.703125;
/// F_crit(2, 6) = 3 (20^(1/3) - 1); p = (1 + F / 3)^-3.
#[test]
fn adequacy_reproduces_hand_computed_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(
        dir.path(),
        "small.csv",
        "# a hand-computed example\n\
         recovery.precharge [kPa],x_stop_1 [m],x_stop_2 [m],x_stop_3 [m],x_model [m]\n\
         100,1,2,3,2.5\n\
         \n\
         400,2,4,6,4\n\
         700,3,3,6,3\n",
    );
    let csv = csv.to_str().unwrap();
    let j = json_of(&[
        "adequacy",
        "--data",
        csv,
        "--model-column",
        "x_model",
        "--params",
        "1",
        "--json",
    ]);
    for key in [
        "cochran_g",
        "cochran_g_crit",
        "homogeneous",
        "s2_reproducibility",
        "s2_adequacy",
        "fisher_f",
        "fisher_f_crit",
        "adequate",
        "df_adequacy",
        "df_reproducibility",
        "p_value",
    ] {
        assert!(j.get(key).is_some(), "`{key}` missing: {j}");
    }
    let x = 2.0 * (60f64.sqrt() - 1.0);
    close(f(&j, "cochran_g"), 0.5, 1e-12);
    close(f(&j, "cochran_g_crit"), x / (x + 2.0), 1e-10);
    assert_eq!(j["homogeneous"], true);
    close(f(&j, "s2_reproducibility"), 8.0 / 3.0, 1e-12);
    close(f(&j, "s2_adequacy"), 1.875, 1e-12);
    close(f(&j, "fisher_f"), 0.703125, 1e-12);
    close(f(&j, "fisher_f_crit"), 3.0 * (20f64.cbrt() - 1.0), 1e-10);
    close(f(&j, "p_value"), 1.234375f64.powi(-3), 1e-10);
    assert_eq!(j["adequate"], true);
    assert_eq!(j["df_adequacy"], 2);
    assert_eq!(j["df_reproducibility"], 6);

    // The human table says the same.
    let out = run(&[
        "adequacy",
        "--data",
        csv,
        "--model-column",
        "x_model",
        "--params",
        "1",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.contains("0.5000") && text.contains("0.7031"), "{text}");
    assert!(
        text.contains("homogeneous") && text.contains("adequate"),
        "{text}"
    );
}

#[test]
fn adequacy_of_the_paper_theory_column() {
    // Table 2's six rows against the paper's own theory column, D = 0. The largest within-row
    // sum of squares is row 5's 8.966e-5 m2 of 1.874e-4 m2 in all.
    let j = json_of(&[
        "adequacy",
        "--data",
        TABLE2,
        "--model-column",
        "x_theory",
        "--params",
        "0",
        "--json",
    ]);
    let rows = table2_rows();
    let ss: Vec<f64> = rows
        .iter()
        .map(|(r, _)| {
            let mean = r.iter().sum::<f64>() / 3.0;
            r.iter().map(|x| (x - mean).powi(2)).sum()
        })
        .collect();
    let total: f64 = ss.iter().sum();
    close(ss[4], 8.966e-5, 1e-3);
    close(f(&j, "cochran_g"), ss[4] / total, 1e-12);
    close(f(&j, "s2_reproducibility"), total / 12.0, 1e-12);
    let lack: f64 = rows
        .iter()
        .map(|(r, t)| (r.iter().sum::<f64>() / 3.0 - t).powi(2))
        .sum();
    close(f(&j, "fisher_f"), 3.0 * lack / 6.0 / (total / 12.0), 1e-12);
    assert_eq!(j["homogeneous"], true);
    assert_eq!(j["df_adequacy"], 6);
    assert_eq!(j["df_reproducibility"], 12);
    // F(6, 12) upper 5 %: 2.996 (tables).
    close(f(&j, "fisher_f_crit"), 2.996, 2e-4);
}

#[test]
fn bad_data_exit_2_naming_the_row_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    // A model column that is not there.
    fails_naming(
        &[
            "adequacy",
            "--data",
            TABLE2,
            "--model-column",
            "x_model",
            "--params",
            "0",
        ],
        &["x_model", "x_theory"],
    );
    // A blank model cell.
    let blank = write(
        d,
        "blank.csv",
        "x_stop_1 [m],x_stop_2 [m],x_theory [m]\n0.40,0.41,0.40\n0.42,0.43,\n",
    );
    fails_naming(
        &[
            "adequacy",
            "--data",
            blank.to_str().unwrap(),
            "--model-column",
            "x_theory",
            "--params",
            "0",
        ],
        &["line 3", "x_theory"],
    );
    // One replicate only.
    let one = write(
        d,
        "one.csv",
        "recovery.volume [cm3],x_stop_1 [m],x_theory [m]\n42,0.40,0.40\n84,0.38,0.38\n",
    );
    for cmd in [
        vec!["adequacy", "--model-column", "x_theory", "--params", "0"],
        vec!["calibrate", REFERENCE, "--fit", "machine.dry_friction"],
    ] {
        let mut args = cmd.clone();
        args.extend(["--data", one.to_str().unwrap()]);
        fails_naming(&args, &["line 1", "x_stop_1 [m]", "two replicate"]);
    }
    // A unit of the wrong dimension.
    let unit = write(
        d,
        "unit.csv",
        "recovery.volume [kg],recovery.precharge [Pa],x_stop_1 [m],x_stop_2 [m]\n\
         42,700000,0.40,0.41\n",
    );
    fails_naming(
        &[
            "calibrate",
            REFERENCE,
            "--data",
            unit.to_str().unwrap(),
            "--fit",
            "machine.dry_friction",
        ],
        &["line 1", "recovery.volume [kg]", "volume"],
    );
    // A setting the config refuses, in row 3 (line 4).
    let refused = write(
        d,
        "refused.csv",
        "recovery.volume [cm3],recovery.precharge [kPa],x_stop_1 [m],x_stop_2 [m]\n\
         42,700,0.40,0.41\n\
         42,400,0.42,0.43\n\
         42,-5,0.44,0.45\n",
    );
    fails_naming(
        &[
            "calibrate",
            REFERENCE,
            "--data",
            refused.to_str().unwrap(),
            "--fit",
            "machine.dry_friction",
        ],
        &["line 4", "recovery.precharge"],
    );
    // A row that ends at the end of the stroke: a 0.3 m stroke and friction held below 1 N.
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let cut = text.find("\n[design]").unwrap_or(text.len());
    let mut short: String = text[..cut]
        .lines()
        .map(|l| {
            if l.starts_with("stroke = ") {
                "stroke = \"0.3 m\"\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    short.push_str("\n[calibration]\n\"machine.dry_friction\" = [\"0 N\", \"1 N\"]\n");
    let short_cfg = write(d, "short.toml", &short);
    let data = write(
        d,
        "two.csv",
        "recovery.volume [cm3],recovery.precharge [kPa],x_stop_1 [m],x_stop_2 [m]\n\
         42,700,0.25,0.26\n\
         84,100,0.27,0.28\n",
    );
    fails_naming(
        &[
            "calibrate",
            short_cfg.to_str().unwrap(),
            "--set",
            "recovery.switch_at=0.29",
            "--data",
            data.to_str().unwrap(),
            "--fit",
            "machine.dry_friction",
        ],
        &[
            "line 2",
            "recovery.volume",
            "recovery.precharge",
            "end of the stroke",
        ],
    );
    // A key the data already set, and an unknown key.
    fails_naming(
        &[
            "calibrate",
            REFERENCE,
            "--data",
            TABLE2,
            "--fit",
            "recovery.volume",
        ],
        &["recovery.volume", "set by the data"],
    );
    fails_naming(
        &[
            "calibrate",
            REFERENCE,
            "--data",
            TABLE2,
            "--fit",
            "machine.dry_frict",
        ],
        &["machine.dry_frict", "machine.dry_friction"],
    );
}

/// The reference calibration of README "Calibration of the reference machine", figure by
/// figure: the fitted values, the RMS, Cochran's and Fisher's tests, what the starts reach, and
/// the written config.
///
/// The fitted values are asserted to the spread of the starts that reach the best level (the
/// solver stops on a relative cost reduction, and in this flat valley that leaves the parameters
/// spread by 0.02 N, 0.02 N s/m, 0.0004 mm and 0.05 mm between them): 0.1 of each unit.
#[test]
fn reference_calibration_on_table2() {
    let dir = tempfile::tempdir().unwrap();
    let out_cfg = dir.path().join("calibrated.toml");
    let j = json_of(&[
        "calibrate",
        REFERENCE,
        "--data",
        TABLE2,
        "--fit",
        REFERENCE_FIT,
        "--write-config",
        out_cfg.to_str().unwrap(),
        "--json",
    ]);
    // The paper's theory column, from the file itself.
    let rows = table2_rows();
    let ss: f64 = rows
        .iter()
        .map(|(r, t)| (r.iter().sum::<f64>() / 3.0 - t).powi(2))
        .sum();
    let theory_rms = (ss / rows.len() as f64).sqrt();
    let rms = f(&j, "rms_m");
    println!("calibrated RMS {rms} m, paper theory RMS {theory_rms} m");
    close(f(&j["reference_rms_m"], "x_theory"), theory_rms, 1e-12);
    assert!(
        (theory_rms - 3.78e-3).abs() < 5e-6,
        "theory RMS {theory_rms}"
    );
    // README: RMS 1.44 mm (1.443 mm printed).
    assert!((rms - 1.443e-3).abs() < 5e-7, "RMS {rms}");
    let fitted = &j["fitted"];
    for (key, readme, tol) in [
        ("machine.dry_friction", 34.23, 0.1),
        ("machine.viscous_friction", 55.09, 0.1),
        ("recovery.switch_at", 0.03999, 1e-4),
        ("cylinder.stroke", 1.0689, 1e-4),
    ] {
        let v = f(fitted, key);
        assert!((v - readme).abs() <= tol, "{key} = {v}, README {readme}");
    }
    assert_eq!(fitted.as_object().unwrap().len(), 4);
    // README's residuals: +1.7, -0.9, -0.7, +0.6, -2.3, +1.6 mm.
    let residuals: Vec<f64> = j["residuals_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (r, readme) in residuals
        .iter()
        .zip([1.70, -0.94, -0.71, 0.62, -2.28, 1.62])
    {
        assert!((r * 1e3 - readme).abs() <= 0.05, "{residuals:?}");
    }
    assert_eq!(residuals.len(), 6);
    // Cochran's G = 0.478 <= 0.616: homogeneous; Fisher's F = 1.20 <= F_crit(2, 12) = 3.89,
    // p = 0.33: adequate.
    let a = &j["adequacy"];
    close(f(a, "cochran_g"), 0.478, 1e-3);
    close(f(a, "cochran_g_crit"), 0.616, 1e-3);
    assert_eq!(a["homogeneous"], true);
    close(f(a, "fisher_f"), 1.20, 1e-3);
    close(f(a, "fisher_f_crit"), 3.89, 2e-3);
    assert!((f(a, "p_value") - 0.335).abs() < 0.005, "{a}");
    assert_eq!(a["adequate"], true);
    assert_eq!(a["df_adequacy"], 2);
    assert_eq!(a["df_reproducibility"], 12);
    // README: "about 1 s" for 3180 simulations; the count depends on the starts.
    let sims = j["simulations"].as_u64().unwrap();
    assert!((2000..5000).contains(&sims), "{sims} simulations");

    // The starts: all four converge; two reach the best minimum (RMS to 1e-9 m, values to the
    // tolerances above), the other two distinct local minima of the valley, at 2.153 mm (no
    // dry friction) and 3.069 mm (the vented reading's old point, 135 N and 0.655 m), which
    // the calibration counts and warns of.
    let starts = j["starts"].as_array().unwrap();
    assert_eq!(starts.len(), 4);
    let converged = |s: &&Value| s["termination"] == "relative cost reduction below tolerance";
    assert!(starts.iter().all(|s| converged(&s)), "{starts:?}");
    let best: Vec<&Value> = starts
        .iter()
        .filter(|s| (f(s, "rms_m") - rms).abs() < 1e-9)
        .collect();
    assert_eq!(best.len(), 2, "{starts:?}");
    for s in &best {
        for (key, tol) in [
            ("machine.dry_friction", 0.1),
            ("machine.viscous_friction", 0.1),
            ("recovery.switch_at", 1e-4),
            ("cylinder.stroke", 1e-4),
        ] {
            let (a, b) = (f(&s["end"], key), f(fitted, key));
            assert!((a - b).abs() <= tol, "{key}: start ends at {a}, fit {b}");
        }
    }
    let mut others: Vec<f64> = starts
        .iter()
        .map(|s| f(s, "rms_m"))
        .filter(|r| (r - rms).abs() >= 1e-9)
        .collect();
    others.sort_by(f64::total_cmp);
    assert!((others[0] - 2.153e-3).abs() < 5e-7 && (others[1] - 3.069e-3).abs() < 5e-7);
    assert_eq!(j["local_minima"], 3, "{}", j["warnings"]);
    let warned = j["warnings"].as_array().unwrap().iter().any(|w| {
        w.as_str().unwrap().starts_with(
            "the starts reached 3 distinct local minima (RMS 1.443 mm, 2.153 mm, 3.069 mm)",
        )
    });
    assert!(warned, "{}", j["warnings"]);
    let keys: Vec<&str> = REFERENCE_FIT.split(',').collect();
    for k in &keys {
        assert!(f(&j["std_error"], k) > 0.0);
        close(f(&j["correlation"][k], k), 1.0, 1e-12);
    }
    // The linearised dry/viscous correlation the README quotes: -0.998.
    let c = f(
        &j["correlation"]["machine.dry_friction"],
        "machine.viscous_friction",
    );
    assert!((c + 0.998).abs() < 0.001, "correlation {c}");

    // The written config keeps the reference's comments and gives the calibrated stops.
    let written = std::fs::read_to_string(&out_cfg).unwrap();
    assert!(written.contains("# PAPER: \"piston diameter"), "{written}");
    assert!(written.contains("calibrated"), "{written}");
    let row1 = json_of(&[
        "simulate",
        out_cfg.to_str().unwrap(),
        "--set",
        "recovery.volume=42cm3",
        "--set",
        "recovery.precharge=700000Pa",
        "--json",
    ]);
    let x_model = f(&j["rows"][0], "x_model_m");
    close(f(&row1, "x_stop_m"), x_model, 1e-5);
    // And records the fit as [calibration.fit]: the keys, values, covariance, dof and data.
    let fit = recorded_fit(&out_cfg);
    assert_eq!(fit.keys, keys);
    assert_eq!((fit.dof, fit.data.as_str()), (2, TABLE2));
    let sha = sha2::Sha256::digest(std::fs::read(TABLE2).unwrap());
    let hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(fit.data_sha256, hex);
    for (a, ka) in keys.iter().enumerate() {
        assert_eq!(fit.values[a], f(fitted, ka));
        close(fit.std_error(a), f(&j["std_error"], ka), 1e-12);
        for (b, kb) in keys.iter().enumerate() {
            assert_eq!(
                fit.covariance[a][b],
                f(&j["covariance"][ka], kb),
                "{ka}, {kb}"
            );
        }
    }
    // The reference config carries this run's record: the same keys, dof and data, values
    // and covariance to 1e-9 (the README quotes the values to 4 digits, as the config
    // writes them).
    let committed = recorded_fit(Path::new(REFERENCE));
    assert_eq!(
        (
            &committed.keys,
            committed.dof,
            &committed.data,
            &committed.data_sha256
        ),
        (&fit.keys, fit.dof, &fit.data, &fit.data_sha256)
    );
    for a in 0..keys.len() {
        close(committed.values[a], fit.values[a], 1e-9);
        for b in 0..keys.len() {
            let scale = (fit.covariance[a][a] * fit.covariance[b][b]).sqrt();
            let d = (committed.covariance[a][b] - fit.covariance[a][b]).abs();
            assert!(d <= 1e-9 * scale, "covariance ({a}, {b}) moved by {d}");
        }
    }
    // Nothing but the written file in the directory (the write was atomic).
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1);
}

/// `--write-config` edits a config whose line is an inline table and whose machine uses dotted
/// keys (the old line editor fell back to a fresh SI config there): comments and units survive.
#[test]
fn write_config_edits_inline_tables_and_dotted_keys() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let supply = "[lines.supply]\n# PAPER, Table 1, piston side (line 1): area of passes 7.85e-5 m2, flow coefficient 0.24.\narea = \"7.85e-5 m2\"\nflow_coefficient = 0.24\n";
    assert!(text.contains(supply));
    let inline =
        "[lines]\nsupply = { area = \"78.5 mm2\", flow_coefficient = 0.24 }  # PAPER: line 1\n";
    // `[machine]` is the first table: its keys become top-level dotted keys.
    let (head, rest) = text.split_once("\n[machine]\n").unwrap();
    let (machine, tail) = rest.split_once("\n[").unwrap();
    let dotted: String = machine
        .lines()
        .map(|l| match l.is_empty() || l.starts_with('#') {
            true => format!("{l}\n"),
            false => format!("machine.{l}\n"),
        })
        .collect();
    let text = format!("{head}\n{dotted}\n[{tail}").replace(supply, inline);
    let config = write(dir.path(), "inline.toml", &text);
    let out_cfg = dir.path().join("out.toml");
    let out = run(&[
        "calibrate",
        config.to_str().unwrap(),
        "--data",
        TABLE2,
        "--fit",
        "machine.dry_friction",
        "--set",
        "lines.supply.area=80mm2",
        "--write-config",
        out_cfg.to_str().unwrap(),
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("could not edit"), "{stderr}");
    let written = std::fs::read_to_string(&out_cfg).unwrap();
    assert!(
        written.contains(
            "supply = { area = \"80.00000 mm2\", flow_coefficient = 0.24 }  \
             # set by --set lines.supply.area=80mm2"
        ),
        "{written}"
    );
    let friction = written
        .lines()
        .find(|l| l.starts_with("machine.dry_friction = \""))
        .unwrap_or_else(|| panic!("{written}"));
    assert!(
        friction.contains(" N\"  # calibrated +- ")
            && friction.contains("--fit machine.dry_friction (RMS"),
        "{friction}"
    );
    assert!(written.contains("machine.mass = \"34 kg\""), "{written}");
    assert!(written.contains("# PAPER: \"piston diameter"), "{written}");
}

/// The RMS the reference config's comments quote (3.07 mm, and 3.78 mm for the paper's theory
/// column) is what the config gives: each Table 2 row simulated with `recovol simulate`, the
/// stop against the replicate mean.
#[test]
fn reference_config_comment_quotes_its_own_rms() {
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let at = text.find("(RMS ").expect("the config quotes its RMS");
    let quoted: Vec<f64> = text[at + 5..]
        .split(" mm")
        .take(2)
        .map(|part| {
            let num = part.rsplit(' ').next().unwrap();
            num.parse()
                .unwrap_or_else(|_| panic!("no number in {part:?}"))
        })
        .collect();
    let csv = std::fs::read_to_string(TABLE2).unwrap();
    let mut ss = 0.0;
    let mut ss_theory = 0.0;
    let mut n = 0.0;
    for line in csv.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let v: Vec<&str> = line.split(',').map(str::trim).collect();
        let x = f(
            &json_of(&[
                "simulate",
                REFERENCE,
                "--set",
                &format!("recovery.volume={}cm3", v[0]),
                "--set",
                &format!("recovery.precharge={}Pa", v[1]),
                "--json",
            ]),
            "x_stop_m",
        );
        let mean = v[2..5]
            .iter()
            .map(|c| c.parse::<f64>().unwrap())
            .sum::<f64>()
            / 3.0;
        ss += (x - mean).powi(2);
        ss_theory += (v[5].parse::<f64>().unwrap() - mean).powi(2);
        n += 1.0;
    }
    assert_eq!(n, 6.0);
    let (rms, theory) = ((ss / n).sqrt() * 1e3, (ss_theory / n).sqrt() * 1e3);
    println!("config RMS {rms:.4} mm, theory {theory:.4} mm; quoted {quoted:?}");
    assert!(
        (rms - quoted[0]).abs() <= 0.005,
        "config gives {rms} mm, comment says {}",
        quoted[0]
    );
    assert!(
        (theory - quoted[1]).abs() <= 0.005,
        "theory {theory} mm, comment says {}",
        quoted[1]
    );
}
