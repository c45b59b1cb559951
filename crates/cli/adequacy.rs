//! `recovol adequacy`: the paper's adequacy test (Cochran, then Fisher) of a model column
//! against the replicates of a measurement file.

use std::process::ExitCode;

use recovol_inverse::calibration::adequacy::{adequacy_test, AdequacyReport};
use recovol_inverse::calibration::measurements::Measurements;
use recovol_model::units::STANDARD_ATMOSPHERE_PA;

use crate::flags::{load_data, AdequacyArgs};
use crate::output::to_json;
use crate::InputError;

pub fn run(args: &AdequacyArgs) -> anyhow::Result<ExitCode> {
    // No config here: gauge units in the file add the standard atmosphere.
    let data = load_data(&args.data, STANDARD_ATMOSPHERE_PA)?;
    let model = model_column(&data, &args.model_column)?;
    let replicates: Vec<&[f64]> = data
        .rows
        .iter()
        .map(|r| r.replicates_m.as_slice())
        .collect();
    let report = adequacy_test(&replicates, &model, args.params, args.alpha).map_err(|e| {
        InputError(anyhow::anyhow!(
            "{}: {}",
            args.data.display(),
            rows_as_lines(&e.to_string(), &data)
        ))
    })?;
    if args.json {
        print!("{}", to_json(&report)?);
    } else {
        print!(
            "{}",
            table(&report, &format!("model column `{}`", args.model_column))
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The model values of a carried-along column, one per row; a missing column or an empty
/// cell is an error naming the column (and the line).
fn model_column(data: &Measurements, name: &str) -> anyhow::Result<Vec<f64>> {
    let Some(c) = data.extra_columns.iter().position(|c| c == name) else {
        let known = if data.extra_columns.is_empty() {
            "the file has no such column (only settings and replicates)".to_string()
        } else {
            format!(
                "the model columns of the file are {}",
                data.extra_columns
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        return Err(InputError(anyhow::anyhow!(
            "--model-column `{name}`: no column `{name}` (name it without the unit); {known}"
        ))
        .into());
    };
    data.rows
        .iter()
        .map(|row| {
            let v = row.extra[c];
            if v.is_finite() {
                Ok(v)
            } else {
                Err(InputError(anyhow::anyhow!(
                    "line {}, column `{name}`: the cell is empty; every row needs a model value",
                    row.line
                ))
                .into())
            }
        })
        .collect()
}

/// The adequacy errors count rows from 0; say which file line they are.
fn rows_as_lines(msg: &str, data: &Measurements) -> String {
    let mut out = msg.to_string();
    for (i, row) in data.rows.iter().enumerate().rev() {
        out = out.replace(
            &format!("row {i} "),
            &format!("row {i} (line {}) ", row.line),
        );
    }
    out
}

/// The human-readable report of the two tests.
pub fn table(r: &AdequacyReport, model: &str) -> String {
    let verdict = |ok: bool, yes: &str, no: &str| if ok { yes } else { no }.to_string();
    let mut out = format!(
        "adequacy of {model}: {} rows x {} replicates, alpha = {}\n",
        r.rows, r.replicates, r.alpha
    );
    let rows = [
        (
            "Cochran's G".to_string(),
            format!(
                "{:.4} (critical {:.4}, p <= {:.3}): {}",
                r.cochran_g,
                r.cochran_g_crit,
                r.cochran_p_value,
                verdict(
                    r.homogeneous,
                    "row variances homogeneous",
                    "row variances NOT homogeneous"
                )
            ),
        ),
        (
            "reproducibility s_y^2".to_string(),
            format!(
                "{:.4e} m2 ({} df)",
                r.s2_reproducibility, r.df_reproducibility
            ),
        ),
        (
            "adequacy s_ad^2".to_string(),
            format!("{:.4e} m2 ({} df)", r.s2_adequacy, r.df_adequacy),
        ),
        (
            "Fisher's F".to_string(),
            format!(
                "{:.4} (critical F({}, {}) = {:.4}, p = {:.4}): {}",
                r.fisher_f,
                r.df_adequacy,
                r.df_reproducibility,
                r.fisher_f_crit,
                r.p_value,
                verdict(r.adequate, "adequate", "NOT adequate")
            ),
        ),
    ];
    for (k, v) in rows {
        out.push_str(&format!("  {k:<24}{v}\n"));
    }
    out
}
