//! A job request: the body of `POST /v1/jobs`, read and validated before anything is stored.
//!
//! `{"command", "config": "<TOML>", "args": {...}, "data": "<CSV>"}`. The args are the CLI's
//! flags with underscores (`target_x`, `payload`, `set`, `stroke_only`), their values the
//! same unit strings, read by the same parsers ([`crate::values`]); the config is parsed with
//! the `set` overrides applied, exactly as the CLI loads a file. Whatever the CLI refuses with
//! exit 2 is refused here with `400` and the same words, the key named.

use recovol_inverse::calibration::measurements::{parse_measurements, Measurements};
use recovol_inverse::design::Optimizer;
use recovol_inverse::request::{CalibrateRequest, DesignRequest, MapRequest};
use recovol_inverse::uncertainty::interval::{CalibrationData, IntervalOptions};
use recovol_model::config::{self, param_keys};
use recovol_model::Params;
use serde_json::{Map, Value};
use sha2::{Digest, Sha256};

use crate::error::ApiError;
use crate::values::{
    pairs, parse_alpha, parse_at_least_one, parse_confidence, parse_grid, parse_payload,
    parse_precharge_axis, parse_starts, parse_volume_axis, Length, Override,
};

/// The commands the service runs.
pub const COMMANDS: [&str; 6] = [
    "simulate",
    "cycle",
    "optimize",
    "report",
    "map",
    "calibrate",
];

/// The body of `POST /v1/jobs`, as stored (the store re-reads it to run the job).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JobRequest {
    pub command: String,
    pub config: String,
    #[serde(default)]
    pub args: Map<String, Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<String>,
}

/// What chooses a design (`optimize`, `report`): the CLI's `DesignArgs`, and the optimiser
/// it makes (with x_stop's interval options).
#[derive(Clone, Debug)]
pub struct DesignInputs {
    pub request: DesignRequest,
    pub optimizer: Optimizer,
}

/// A command with its arguments read into typed values.
#[derive(Clone, Debug)]
pub enum Command {
    Simulate,
    Cycle,
    Optimize(DesignInputs),
    Report(DesignInputs),
    Map(MapRequest),
    Calibrate {
        fit: Vec<String>,
        solver: CalibrateRequest,
        /// `cross_validate`: the calibration with its information criteria and leave-one-out.
        cross_validate: bool,
        data: Measurements,
    },
}

/// A request that passed every check: ready to run.
#[derive(Clone, Debug)]
pub struct Job {
    pub request: JobRequest,
    pub command: Command,
    /// The config with the `set` overrides applied.
    pub params: Params,
    /// The `set` overrides as given.
    pub overrides: Vec<Override>,
    /// x_stop's interval options: with the calibration's data when `data` is theirs (the
    /// CLI's `--data`).
    pub interval: IntervalOptions,
}

impl JobRequest {
    /// Read the body: a JSON object with a string `command` and `config`, an object `args`
    /// and a string `data`; any other field is refused by name.
    pub fn from_json(body: &[u8]) -> Result<JobRequest, ApiError> {
        let value: Value = serde_json::from_slice(body)
            .map_err(|e| ApiError::bad_request(format!("the body is not valid JSON: {e}")))?;
        let Value::Object(mut obj) = value else {
            return Err(ApiError::bad_request(
                "the body must be a JSON object: {\"command\", \"config\", \"args\", \"data\"}",
            ));
        };
        let string = |obj: &mut Map<String, Value>, k: &str, required: bool| match obj.remove(k) {
            Some(Value::String(s)) => Ok(Some(s)),
            None | Some(Value::Null) if !required => Ok(None),
            None | Some(Value::Null) => Err(ApiError::invalid(
                k,
                "",
                "the field is missing; allowed: a string",
            )),
            Some(v) => Err(ApiError::invalid(
                k,
                &v.to_string(),
                &format!("a {}, not a string; allowed: a string", kind(&v)),
            )),
        };
        let command = string(&mut obj, "command", true)?.unwrap_or_default();
        let config = string(&mut obj, "config", true)?.unwrap_or_default();
        let data = string(&mut obj, "data", false)?;
        let args = match obj.remove("args") {
            None | Some(Value::Null) => Map::new(),
            Some(Value::Object(m)) => m,
            Some(v) => {
                return Err(ApiError::invalid(
                    "args",
                    &v.to_string(),
                    &format!(
                        "a {}, not an object; allowed: an object of the command's flags",
                        kind(&v)
                    ),
                ))
            }
        };
        if let Some(k) = obj.keys().next() {
            return Err(ApiError::invalid(
                k,
                "",
                "unknown field; allowed: command, config, args, data",
            ));
        }
        Ok(JobRequest {
            command,
            config,
            args,
            data,
        })
    }

    /// The content address: the same command, config text, arguments and data with the same
    /// recovol version give the same key (and the stored result).
    pub fn key(&self) -> String {
        let canonical = serde_json::json!({
            "recovol": env!("CARGO_PKG_VERSION"),
            "command": self.command,
            "config": self.config,
            "args": self.args,
            "data": self.data,
        });
        hex(&Sha256::digest(canonical.to_string().as_bytes()))
    }

    /// Check everything the CLI checks before it computes: the command, every argument, the
    /// config with its overrides, the problem the command builds.
    pub fn validate(&self) -> Result<Job, ApiError> {
        if !COMMANDS.contains(&self.command.as_str()) {
            return Err(ApiError::invalid(
                "command",
                &self.command,
                &format!("unknown command; allowed: {}", COMMANDS.join(", ")),
            ));
        }
        let mut args = Args::new(&self.command, self.args.clone());
        let overrides = args
            .list("set")?
            .into_iter()
            .map(|s| {
                s.parse::<Override>()
                    .map_err(|e| ApiError::invalid("set", &s, &e))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let params = config::parse_str(&self.config, &pairs(&overrides))?;
        let interval = self.interval_options(&params)?;
        let command = match self.command.as_str() {
            "simulate" => Command::Simulate,
            "cycle" => Command::Cycle,
            "optimize" => Command::Optimize(design(&mut args, &params, &interval)?),
            "report" => Command::Report(design(&mut args, &params, &interval)?),
            "map" => map(&mut args, &params)?,
            _ => self.calibrate(&mut args, &params)?,
        };
        if self.data.is_some() && matches!(command, Command::Map(_)) {
            return Err(ApiError::invalid(
                "data",
                "(CSV)",
                "map reads no data; allowed: data with calibrate, report, or the calibration's \
                 data with simulate, cycle and optimize",
            ));
        }
        args.finish()?;
        Ok(Job {
            request: self.clone(),
            command,
            params,
            overrides,
            interval,
        })
    }

    /// The CLI's `--data` for x_stop's interval: `data` must be the text `[calibration.fit]`
    /// records (its SHA-256) for simulate, cycle and optimize; a report's `data` re-checks the
    /// calibration and, when it is the fit's, gives the profile too.
    fn interval_options(&self, params: &Params) -> Result<IntervalOptions, ApiError> {
        let profiled = ["simulate", "cycle", "optimize", "report"];
        let (Some(text), true) = (&self.data, profiled.contains(&self.command.as_str())) else {
            return Ok(IntervalOptions::default());
        };
        match CalibrationData::of_fit(params, text.as_bytes()) {
            Ok(data) => Ok(IntervalOptions::default().with_data(Some(data))),
            Err(_) if self.command == "report" => Ok(IntervalOptions::default()),
            Err(e) => Err(ApiError::invalid("data", "(CSV)", &e.to_string())),
        }
    }

    fn calibrate(&self, args: &mut Args, params: &Params) -> Result<Command, ApiError> {
        let fit = args.list("fit")?;
        if fit.is_empty() {
            return Err(ApiError::invalid(
                "fit",
                "",
                "no key to fit; allowed: config keys, e.g. [\"machine.dry_friction\"]",
            ));
        }
        let known = param_keys();
        for k in &fit {
            if !known.contains(&k.as_str()) {
                return Err(ApiError::invalid(
                    "fit",
                    k,
                    &format!("not a parameter key; allowed: {}", known.join(", ")),
                ));
            }
        }
        let starts = args
            .parsed("starts", parse_at_least_one)?
            .unwrap_or(CalibrateRequest::DEFAULT_STARTS);
        let alpha = args
            .parsed("alpha", parse_alpha)?
            .unwrap_or(CalibrateRequest::DEFAULT_ALPHA);
        let cross_validate = args.flag("cross_validate")?;
        let text = self.data.as_deref().ok_or_else(|| {
            ApiError::invalid("data", "", "calibrate needs the measurements; allowed: the CSV text, as `recovol calibrate --data` reads it")
        })?;
        let data = parse_measurements(text, params.ambient.pressure_pa)
            .map_err(|e| ApiError::invalid("data", "(CSV)", &e.to_string()))?;
        Ok(Command::Calibrate {
            fit,
            solver: CalibrateRequest { starts, alpha },
            cross_validate,
            data,
        })
    }
}

/// `optimize` and `report`: the design flags, the optimiser they make with `interval`, and
/// the problem they make checked.
fn design(
    args: &mut Args,
    params: &Params,
    interval: &IntervalOptions,
) -> Result<DesignInputs, ApiError> {
    let request = DesignRequest {
        target_x: args
            .parsed("target_x", |s| s.parse::<Length>())?
            .map(Into::into),
        payload: args.parsed("payload", parse_payload)?,
        grid: (args.parsed("grid", parse_grid)?).unwrap_or(DesignRequest::DEFAULT_GRID),
        starts: (args.parsed("starts", parse_starts)?).unwrap_or(DesignRequest::DEFAULT_STARTS),
        confidence: args.parsed("confidence", parse_confidence)?,
        stroke_only: args.flag("stroke_only")?,
    };
    let optimizer = request.optimizer(interval.clone())?;
    let problem = request.untargeted(params)?;
    request.targeted(problem.clone()).map_err(|e| {
        ApiError::bad_request(match request.millimetre_hint(&problem) {
            Some(h) => format!("{e}; target_x: {h}"),
            None => e.to_string(),
        })
    })?;
    Ok(DesignInputs { request, optimizer })
}

/// `map`: the two axes, the switch mode, the judge; the study they make checked.
fn map(args: &mut Args, params: &Params) -> Result<Command, ApiError> {
    let precharge = args
        .parsed("precharge", parse_precharge_axis)?
        .ok_or_else(|| {
            ApiError::invalid(
                "precharge",
                "",
                "map needs the precharge axis; allowed: LO..HI:N, e.g. 0barg..6barg:50",
            )
        })?;
    let volume = args.parsed("volume", parse_volume_axis)?.ok_or_else(|| {
        ApiError::invalid(
            "volume",
            "",
            "map needs the volume axis; allowed: LO..HI:N, e.g. 10cm3..200cm3:50",
        )
    })?;
    let solve_switch = args.flag("solve_switch")?;
    let target = args.parsed("target_x", |s| s.parse::<Length>())?;
    if target.is_some() && !solve_switch {
        return Err(ApiError::invalid(
            "target_x",
            "",
            "target_x needs solve_switch; allowed: with \"solve_switch\": true",
        ));
    }
    let request = MapRequest {
        precharge,
        volume,
        solve_switch,
        target_x_m: target.map(|x| x.m),
        stroke_only: args.flag("stroke_only")?,
    };
    request.study(params.clone())?;
    Ok(Command::Map(request))
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// Lowercase hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The `args` object, read key by key; what is left at the end is an unknown argument.
struct Args {
    command: String,
    map: Map<String, Value>,
    seen: Vec<&'static str>,
}

impl Args {
    fn new(command: &str, map: Map<String, Value>) -> Self {
        Args {
            command: command.to_string(),
            map,
            seen: Vec::new(),
        }
    }

    /// A value given as a string or a number (`"0.40"`, `0.4`), as its text.
    fn text(&mut self, key: &'static str) -> Result<Option<String>, ApiError> {
        self.seen.push(key);
        match self.map.remove(key) {
            None | Some(Value::Null) => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(Value::Number(n)) => Ok(Some(n.to_string())),
            Some(v) => Err(ApiError::invalid(
                key,
                &v.to_string(),
                &format!("a {}; allowed: a string or a number", kind(&v)),
            )),
        }
    }

    /// A value read by the CLI's parser for the flag.
    fn parsed<T>(
        &mut self,
        key: &'static str,
        parse: impl Fn(&str) -> Result<T, String>,
    ) -> Result<Option<T>, ApiError> {
        match self.text(key)? {
            None => Ok(None),
            Some(t) => parse(&t)
                .map(Some)
                .map_err(|e| ApiError::invalid(key, &t, &e)),
        }
    }

    /// A switch (`"stroke_only": true`).
    fn flag(&mut self, key: &'static str) -> Result<bool, ApiError> {
        self.seen.push(key);
        match self.map.remove(key) {
            None | Some(Value::Null) => Ok(false),
            Some(Value::Bool(b)) => Ok(b),
            Some(v) => Err(ApiError::invalid(
                key,
                &v.to_string(),
                &format!("a {}; allowed: true or false", kind(&v)),
            )),
        }
    }

    /// A repeated flag: an array of strings (or one string; `fit` also splits at commas).
    fn list(&mut self, key: &'static str) -> Result<Vec<String>, ApiError> {
        self.seen.push(key);
        let items = match self.map.remove(key) {
            None | Some(Value::Null) => return Ok(Vec::new()),
            Some(Value::String(s)) => vec![s],
            Some(Value::Array(a)) => a
                .into_iter()
                .map(|v| match v {
                    Value::String(s) => Ok(s),
                    v => Err(ApiError::invalid(
                        key,
                        &v.to_string(),
                        &format!("an item is a {}; allowed: strings", kind(&v)),
                    )),
                })
                .collect::<Result<_, _>>()?,
            Some(v) => {
                return Err(ApiError::invalid(
                    key,
                    &v.to_string(),
                    &format!("a {}; allowed: an array of strings", kind(&v)),
                ))
            }
        };
        Ok(if key == "fit" {
            items
                .iter()
                .flat_map(|s| s.split(','))
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
                .collect()
        } else {
            items
        })
    }

    fn finish(self) -> Result<(), ApiError> {
        match self.map.keys().next() {
            None => Ok(()),
            Some(k) => {
                let mut allowed = self.seen.clone();
                allowed.dedup();
                Err(ApiError::invalid(
                    k,
                    &self.map[k].to_string(),
                    &format!(
                        "not an argument of {}; allowed: {}",
                        self.command,
                        allowed.join(", ")
                    ),
                ))
            }
        }
    }
}
