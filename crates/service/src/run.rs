//! Running a validated job: the library calls the CLI's command makes, and its outputs in the
//! CLI's encoding (`recovol_report::json`), so a job's result is the CLI's `--json` for the same
//! inputs, its trajectory the CLI's `--trajectory` CSV and its report the CLI's HTML.

use recovol_inverse::calibration::calibrate;
use recovol_inverse::selection::assess::assess;
use recovol_inverse::studies::signoff::{ProvenanceData, SignoffOptions, SignoffStudy};
use recovol_inverse::uncertainty::interval;
use recovol_model::cycle::{steady_state, SteadyOptions};
use recovol_model::{simulate, SimOptions};
use recovol_report::json::{to_csv, to_json, CycleReport, SimulateReport};
use recovol_report::signoff::{self, Header, SignOff};

use crate::request::{Command, DesignInputs, Job};

/// What a job leaves: its result (JSON text) and the files its command makes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    /// The CLI's `--json` output, byte for byte (wall time aside).
    pub result: String,
    /// `report`: the sign-off report.
    pub report_html: Option<String>,
    /// `simulate` and `cycle`: the trajectory (the steady cycle's for `cycle`).
    pub trajectory_csv: Option<String>,
}

/// Run the job on this thread (and the rayon pool it is installed on). The error is the
/// message the CLI prints after `error: `.
pub fn execute(job: &Job) -> Result<Outputs, String> {
    let params = &job.params;
    let text = |e: &dyn std::fmt::Display| format!("{e:#}");
    match &job.command {
        Command::Simulate => {
            let opts = SimOptions {
                trajectory: true,
                ..Default::default()
            };
            let stroke = simulate(params, &opts).map_err(|e| text(&e))?;
            let i =
                interval::of_stroke(params, &stroke.result, &job.interval).map_err(|e| text(&e))?;
            let report = SimulateReport::new(&stroke.result, i.as_ref());
            Ok(Outputs {
                result: to_json(&report).map_err(|e| text(&e))?,
                trajectory_csv: Some(csv_text(&stroke.trajectory)?),
                report_html: None,
            })
        }
        Command::Cycle => {
            let opts = SimOptions {
                trajectory: true,
                ..Default::default()
            };
            let steady = steady_state(params, &opts, &SteadyOptions::default(), None)
                .map_err(|e| text(&e))?;
            let i = interval::of_cycle(params, &steady, &job.interval).map_err(|e| text(&e))?;
            Ok(Outputs {
                result: to_json(&CycleReport::new(&steady, i.as_ref())).map_err(|e| text(&e))?,
                trajectory_csv: Some(csv_text(&steady.steady.trajectory)?),
                report_html: None,
            })
        }
        Command::Optimize(d) => {
            // Validated when the job was accepted.
            let problem = d.request.problem(params).map_err(|e| e.to_string())?;
            let result = d.optimizer.optimize(&problem).map_err(|e| text(&e))?;
            Ok(Outputs {
                result: to_json(&result).map_err(|e| text(&e))?,
                ..Default::default()
            })
        }
        Command::Report(d) => report(job, d),
        Command::Map(m) => {
            let study = m.study(params.clone()).map_err(|e| text(&e))?;
            let progress = |done: usize, total: usize| {
                recovol_model::cancel::progress(done as f64 / total.max(1) as f64)
            };
            let map = study.run(Some(&progress)).map_err(|e| text(&e))?;
            Ok(Outputs {
                result: to_json(&map).map_err(|e| text(&e))?,
                ..Default::default()
            })
        }
        Command::Calibrate {
            fit,
            solver,
            cross_validate,
            data,
        } => {
            let opts = solver.options();
            let result = if *cross_validate {
                let a = assess(params, data, fit, &opts).map_err(|e| text(&e))?;
                to_json(&a)
            } else {
                let cal = calibrate(params, data, fit, &opts).map_err(|e| text(&e))?;
                to_json(&cal)
            };
            Ok(Outputs {
                result: result.map_err(|e| text(&e))?,
                ..Default::default()
            })
        }
    }
}

/// The sign-off report: the HTML and its numbers (the result).
fn report(job: &Job, d: &DesignInputs) -> Result<Outputs, String> {
    let text = &job.request.config;
    let overrides = crate::values::pairs(&job.overrides);
    let header = Header {
        machine: signoff::machine_name(text, "machine"),
        config_path: "(the request's config)".into(),
        config_sha256: signoff::sha256_hex(text.as_bytes()),
        recovol_version: env!("CARGO_PKG_VERSION").to_string(),
        date_utc: signoff::now_utc(),
        command_line: command_line(job),
        overrides: job.overrides.iter().map(|o| o.text.clone()).collect(),
    };
    let study = SignoffStudy {
        params: &job.params,
        payload: d.request.payload(&job.params),
        target_x_m: d.request.target_x_m(),
        config_text: text,
        data: ProvenanceData::Given(job.request.data.clone()),
        override_keys: overrides.iter().map(|(k, _)| k.clone()).collect(),
        optimizer: d.optimizer.clone(),
        judge: d.request.judge(),
    };
    let study = study
        .run(&SignoffOptions::default())
        .map_err(|e| e.to_string())?;
    let report = SignOff::new(header, study);
    let html = recovol_report::html::render(&report).map_err(|e| e.to_string())?;
    Ok(Outputs {
        result: to_json(&report.json()).map_err(|e| e.to_string())?,
        report_html: Some(html),
        trajectory_csv: None,
    })
}

/// The request as the report's header quotes it.
fn command_line(job: &Job) -> String {
    format!(
        "POST /v1/jobs {{\"command\": \"report\", \"args\": {}}}",
        serde_json::Value::Object(job.request.args.clone())
    )
}

fn csv_text<T: serde::Serialize>(rows: &[T]) -> Result<String, String> {
    let bytes = to_csv(rows).map_err(|e| format!("cannot encode the trajectory: {e}"))?;
    String::from_utf8(bytes).map_err(|e| format!("cannot encode the trajectory: {e}"))
}
