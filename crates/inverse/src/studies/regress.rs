//! Nightly regression (`recovol regress`; its table is `recovol_report::regress`): optimise every `*.toml` config of a folder (each with
//! its own `[design]`, at its own `machine.mass`), compare each answer with a baseline file,
//! and say what moved.
//!
//! * What a design is judged by ([`Judge`]): its periodic steady cycle (the default) or one
//!   stroke (`--stroke-only`, the paper's view). A run, a shard and a baseline each say which
//!   (`judged_by`); a run is never compared with a baseline judged otherwise.
//! * Compared, each with a tolerance: `savings` (absolute, a fraction: the steady cycle's
//!   savings against the conventional cycle, or the stroke's under `--stroke-only`), `air_kg`
//!   (relative: the air per cycle, or per stroke), `x_stop_m` (absolute, m), the chosen
//!   `precharge_pa` and `volume_m3` (relative), `switch_at_m` (absolute, m), the
//!   `simulations` count (relative) and, under the cycle, `steady_precharge_pa` (relative) and
//!   `cycle_time_s` (absolute, s). A field is out of tolerance when |current - baseline|
//!   exceeds its tolerance (strictly: a zero tolerance demands equality). Any field out of
//!   tolerance fails the case, improvements included, so a baseline only ever changes through
//!   a deliberate `--update`.
//! * The baseline file ([`Baseline`]) holds the tolerances, the judgement and one entry per
//!   config, sorted by file name; nothing in it depends on the time, the machine or the thread
//!   count, and floats are written by serde_json (shortest round-trip form), so the same inputs
//!   give the same bytes. Its `format` is versioned ([`BASELINE_FORMAT`]); a baseline of an
//!   older format is refused with the instruction to rewrite it with `--update` (which reads
//!   its tolerances and replaces it).
//! * Shards: `I/N` (1-based) takes the configs whose FNV-1a hash of the file name, mod N, is
//!   I - 1: a partition that depends on the name alone, so adding a config moves no other.
//!   A shard's [`Run`] carries its `shard`; [`merge`] checks that shards 1..N are all there
//!   once, with the same tolerances, and joins them into the run the unsharded command gives,
//!   byte for byte once serialised.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::design::{DesignProblem, DesignResult, Optimizer, Payload, StopCoordinates};
use crate::document;
use crate::error::InverseError;
use crate::judge::Judge;
use recovol_model::config;

/// `format` of a baseline file. /2: judged by the steady cycle or one stroke (`judged_by`),
/// with the air, the steady precharge and the cycle time (/1 judged one stroke only).
pub const BASELINE_FORMAT: &str = "recovol-regress-baseline/2";
/// `format` of a run (and of a shard's output).
pub const RUN_FORMAT: &str = "recovol-regress-run/2";
/// What every baseline format's name starts with (the number after it is the version).
const BASELINE_FORMAT_STEM: &str = "recovol-regress-baseline/";

/// [`Judge`] as a baseline and a run write it: `"cycle"` or `"stroke"`.
#[derive(Serialize, Deserialize, JsonSchema)]
#[serde(remote = "Judge", rename_all = "snake_case")]
enum JudgeDef {
    Cycle,
    Stroke,
}

/// How a judgement reads in messages and tables.
pub fn judged_by_text(judge: Judge) -> &'static str {
    match judge {
        Judge::Cycle => "the steady cycle",
        Judge::Stroke => "one stroke (--stroke-only)",
    }
}

/// What goes wrong before any comparison is always the caller's input (exit 2).
fn bad<T>(msg: String) -> Result<T, InverseError> {
    Err(InverseError::BadInput(msg))
}

/// How far each compared field may move before the case fails.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Tolerances {
    /// Savings, absolute, as a fraction of the baseline air (0.002 = 0.2 percentage points).
    pub savings: f64,
    /// Air per cycle (or per stroke), relative.
    pub air_rel: f64,
    /// Stop coordinate, absolute, m.
    pub x_stop_m: f64,
    /// Chosen precharge, relative (0.01 = 1 %).
    pub precharge_rel: f64,
    /// Chosen additional volume, relative.
    pub volume_rel: f64,
    /// Chosen switching point, absolute, m.
    pub switch_at_m: f64,
    /// Simulation count of the optimisation, relative.
    pub simulations_rel: f64,
    /// The steady cycle's precharge, relative.
    pub steady_precharge_rel: f64,
    /// The steady cycle's time, absolute, s.
    pub cycle_time_s: f64,
}

impl Default for Tolerances {
    /// The optimiser states its air to 0.2 % and solves x_stop to 1 um; the settings along the
    /// flat valley of the air cost move more than the air does, hence the looser settings, and
    /// the steady precharge and the cycle time follow the settings.
    fn default() -> Self {
        Tolerances {
            savings: 0.002,
            air_rel: 0.005,
            x_stop_m: 2e-4,
            precharge_rel: 0.01,
            volume_rel: 0.01,
            switch_at_m: 5e-4,
            simulations_rel: 0.10,
            steady_precharge_rel: 0.01,
            cycle_time_s: 0.01,
        }
    }
}

impl Tolerances {
    /// Every tolerance finite and >= 0.
    pub fn validate(&self) -> Result<(), InverseError> {
        for (name, v) in self.named() {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!(
                    "tolerance `{name}` = {v} must be a finite number >= 0"
                ));
            }
        }
        Ok(())
    }

    fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("savings", self.savings),
            ("air_rel", self.air_rel),
            ("x_stop_m", self.x_stop_m),
            ("precharge_rel", self.precharge_rel),
            ("volume_rel", self.volume_rel),
            ("switch_at_m", self.switch_at_m),
            ("simulations_rel", self.simulations_rel),
            ("steady_precharge_rel", self.steady_precharge_rel),
            ("cycle_time_s", self.cycle_time_s),
        ]
    }
}

/// Overrides of single tolerances (from flags); None keeps the baseline's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ToleranceOverrides {
    pub savings: Option<f64>,
    pub air_rel: Option<f64>,
    pub x_stop_m: Option<f64>,
    pub precharge_rel: Option<f64>,
    pub volume_rel: Option<f64>,
    pub switch_at_m: Option<f64>,
    pub simulations_rel: Option<f64>,
    pub steady_precharge_rel: Option<f64>,
    pub cycle_time_s: Option<f64>,
}

impl ToleranceOverrides {
    /// `base` with these overrides applied, validated.
    pub fn apply(&self, base: Tolerances) -> Result<Tolerances, InverseError> {
        let t = Tolerances {
            savings: self.savings.unwrap_or(base.savings),
            air_rel: self.air_rel.unwrap_or(base.air_rel),
            x_stop_m: self.x_stop_m.unwrap_or(base.x_stop_m),
            precharge_rel: self.precharge_rel.unwrap_or(base.precharge_rel),
            volume_rel: self.volume_rel.unwrap_or(base.volume_rel),
            switch_at_m: self.switch_at_m.unwrap_or(base.switch_at_m),
            simulations_rel: self.simulations_rel.unwrap_or(base.simulations_rel),
            steady_precharge_rel: self
                .steady_precharge_rel
                .unwrap_or(base.steady_precharge_rel),
            cycle_time_s: self.cycle_time_s.unwrap_or(base.cycle_time_s),
        };
        t.validate()?;
        Ok(t)
    }
}

/// What is compared of one config's optimisation (at its `machine.mass`), as judged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CaseResult {
    /// Judged by the cycle: the steady cycle's savings against the conventional cycle over
    /// the same travel; by one stroke: the stroke's.
    pub savings: f64,
    /// The air the design is judged by, kg: per steady cycle (forward + return + top-up), or
    /// per stroke (supply + precharge).
    pub air_kg: f64,
    /// The stop (under the cycle: the steady cycle's forward stroke's), machine coordinates.
    pub x_stop_m: f64,
    /// The configured precharge p_PB (under the cycle with `"recovered"` only the first
    /// cycle's: the steady one is `steady_precharge_pa`).
    pub precharge_pa: f64,
    pub volume_m3: f64,
    pub switch_at_m: f64,
    pub simulations: u64,
    /// The precharge the steady cycle runs with, Pa (null judged by one stroke).
    pub steady_precharge_pa: Option<f64>,
    /// The steady cycle's time (forward, dwells, return), s (null judged by one stroke).
    pub cycle_time_s: Option<f64>,
}

/// One baseline entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BaselineCase {
    /// The config's file name.
    pub config: String,
    #[serde(flatten)]
    pub result: CaseResult,
}

/// The baseline file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    pub format: String,
    /// What the designs were judged by: `"cycle"` or `"stroke"`.
    #[serde(with = "JudgeDef")]
    pub judged_by: Judge,
    #[serde(default)]
    pub tolerances: Tolerances,
    /// Sorted by config name.
    pub cases: Vec<BaselineCase>,
}

/// A baseline file as `--update` finds it.
#[derive(Clone, Debug, PartialEq)]
pub enum Previous {
    /// Of the current format.
    Current(Baseline),
    /// Of an older format: its tolerances carry over (the defaults for what it lacks); its
    /// cases are not compared.
    Older {
        format: String,
        tolerances: Tolerances,
    },
}

/// The `format` of a document's body, if it has a string `format`.
fn format_of(body: &serde_json::Value) -> Option<String> {
    body.get("format")?.as_str().map(str::to_string)
}

/// The version number of a baseline format name (`recovol-regress-baseline/N`).
fn version_of(format: &str) -> Option<u32> {
    format.strip_prefix(BASELINE_FORMAT_STEM)?.parse().ok()
}

fn current_version() -> u32 {
    version_of(BASELINE_FORMAT).unwrap_or(0)
}

impl Baseline {
    /// Read and check a baseline file.
    pub fn read(path: &Path) -> Result<Baseline, InverseError> {
        let text = std::fs::read_to_string(path).or_else(|e| {
            bad(format!(
                "cannot read the baseline {}: {e}{}",
                path.display(),
                if e.kind() == std::io::ErrorKind::NotFound {
                    " (create it with `recovol regress DIR --baseline FILE --update`)"
                } else {
                    ""
                }
            ))
        })?;
        Self::parse(&text).map_err(|e| {
            let e = e.to_string();
            let rerun = if e.contains("older baseline format") {
                format!(
                    ": rewrite it with `recovol regress CONFIGS_DIR --baseline {} --update`",
                    path.display()
                )
            } else {
                String::new()
            };
            InverseError::BadInput(format!("baseline {}: {e}{rerun}", path.display()))
        })
    }

    /// Read a baseline for `--update`: one of the current format, or the tolerances of an
    /// older one. Anything else (not a baseline, a newer format) is refused as by [`read`].
    ///
    /// [`read`]: Baseline::read
    pub fn read_previous(path: &Path) -> Result<Previous, InverseError> {
        let text = std::fs::read_to_string(path)
            .or_else(|e| bad(format!("cannot read the baseline {}: {e}", path.display())))?;
        let in_file =
            |e: InverseError| InverseError::BadInput(format!("baseline {}: {e}", path.display()));
        let body = document::body(&text).map_err(in_file)?;
        match format_of(&body) {
            Some(f) if version_of(&f).is_some_and(|v| v < current_version()) => {
                let tolerances = body
                    .get("tolerances")
                    .cloned()
                    .map(serde_json::from_value::<Tolerances>)
                    .transpose()
                    .or_else(|e| {
                        bad(format!(
                            "baseline {}: its tolerances do not read: {e}",
                            path.display()
                        ))
                    })?
                    .unwrap_or_default();
                tolerances.validate().map_err(|e| {
                    InverseError::BadInput(format!("baseline {}: {e}", path.display()))
                })?;
                Ok(Previous::Older {
                    format: f,
                    tolerances,
                })
            }
            _ => Self::from_body(body)
                .map(Previous::Current)
                .map_err(in_file),
        }
    }

    /// Parse and check a baseline's text (with the envelope of [`document`], or without it:
    /// written before the envelope).
    pub fn parse(text: &str) -> Result<Baseline, InverseError> {
        Self::from_body(document::body(text)?)
    }

    /// Check a baseline's body (its envelope removed).
    fn from_body(body: serde_json::Value) -> Result<Baseline, InverseError> {
        // The format first: an older baseline lacks fields of this one.
        match format_of(&body) {
            Some(f) if f == BASELINE_FORMAT => {}
            Some(f) if version_of(&f).is_some_and(|v| v < current_version()) => {
                return bad(format!(
                    "format {f:?} is an older baseline format than {BASELINE_FORMAT:?} (it \
                     judged designs by one stroke and lacks the air, the steady precharge and \
                     the cycle time)"
                ));
            }
            Some(f) if version_of(&f).is_some() => {
                return bad(format!(
                    "format {f:?} is newer than {BASELINE_FORMAT:?}: it was written by a newer \
                     recovol"
                ));
            }
            Some(f) => return bad(format!("format {f:?} is not {BASELINE_FORMAT:?}")),
            None => {}
        }
        let mut b: Baseline = serde_json::from_value(body)
            .or_else(|e| bad(format!("not a valid baseline file: {e}")))?;
        b.tolerances.validate()?;
        b.cases.sort_by(|a, c| a.config.cmp(&c.config));
        if let Some(w) = b.cases.windows(2).find(|w| w[0].config == w[1].config) {
            return bad(format!("config {} appears twice", w[0].config));
        }
        Ok(b)
    }

    /// The baseline a run's current results make, with the run's tolerances and judgement.
    /// Fails when a case has no result (failed); a case with only a baseline (missing) is
    /// dropped: the config is gone.
    pub fn from_run(run: &Run) -> Result<Baseline, InverseError> {
        let failed: Vec<&str> = run
            .cases
            .iter()
            .filter(|c| c.status == Status::Failed)
            .map(|c| c.config.as_str())
            .collect();
        if !failed.is_empty() {
            return bad(format!(
                "cannot write a baseline: the optimisation failed for {}",
                failed.join(", ")
            ));
        }
        Ok(Baseline {
            format: BASELINE_FORMAT.into(),
            judged_by: run.judged_by,
            tolerances: run.tolerances,
            cases: run
                .cases
                .iter()
                .filter_map(|c| {
                    c.current.map(|result| BaselineCase {
                        config: c.config.clone(),
                        result,
                    })
                })
                .collect(),
        })
    }

    fn get(&self, name: &str) -> Option<&CaseResult> {
        self.cases
            .binary_search_by(|c| c.config.as_str().cmp(name))
            .ok()
            .map(|i| &self.cases[i].result)
    }
}

/// One shard of `count`, `index` 1-based.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `I/N` with 1 <= I <= N.
    pub fn parse(text: &str) -> Result<Shard, InverseError> {
        let msg = |why: &str| {
            InverseError::BadInput(format!(
                "--shard {text:?}: {why}; write I/N with 1 <= I <= N, e.g. 2/4"
            ))
        };
        let (i, n) = text.split_once('/').ok_or_else(|| msg("no `/`"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| msg("I is not a whole number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| msg("N is not a whole number"))?;
        if count == 0 || index == 0 || index > count {
            return Err(msg("out of range"));
        }
        Ok(Shard { index, count })
    }

    /// Whether a config (by file name) belongs to this shard.
    pub fn holds(&self, name: &str) -> bool {
        shard_of(name, self.count) == self.index
    }
}

/// The shard (1-based, of `count`) a config name belongs to: FNV-1a (64 bit) of the name's
/// bytes, mod `count`, plus 1. Fixed, so every machine and version partitions alike.
pub fn shard_of(name: &str, count: usize) -> usize {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    (h % count.max(1) as u64) as usize + 1
}

/// How a case came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Every field within tolerance.
    Ok,
    /// A field beyond its tolerance (see `moved`).
    Moved,
    /// The config is not in the baseline.
    New,
    /// The baseline has the config but the folder does not.
    Missing,
    /// The optimisation failed (see `error`).
    Failed,
}

impl Status {
    /// The name used in the JSON and the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Moved => "moved",
            Status::New => "new",
            Status::Missing => "missing",
            Status::Failed => "failed",
        }
    }
}

/// One field beyond its tolerance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Moved {
    /// `savings`, `air_kg`, `x_stop_m`, `precharge_pa`, `volume_m3`, `switch_at_m`,
    /// `simulations`, `steady_precharge_pa` or `cycle_time_s`.
    pub field: String,
    pub baseline: f64,
    pub current: f64,
    /// current - baseline.
    pub change: f64,
    /// The allowed |change| in the field's unit (a relative tolerance times the baseline).
    pub allowed: f64,
    /// `regressed` (less savings, more air, more simulations), `improved` (the opposite) or
    /// `changed`.
    pub verdict: String,
}

/// One config's comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CaseReport {
    pub config: String,
    pub status: Status,
    pub current: Option<CaseResult>,
    pub baseline: Option<CaseResult>,
    pub moved: Vec<Moved>,
    pub error: Option<String>,
}

/// Counts per status.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    pub cases: usize,
    pub ok: usize,
    pub moved: usize,
    pub new: usize,
    pub missing: usize,
    pub failed: usize,
}

/// A run over a folder (or one shard of it): `recovol regress --json` and the shard files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Run {
    pub format: String,
    /// Present in a shard's output only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// What the designs were judged by (`"cycle"`: `savings` and `air_kg` are per steady
    /// cycle; `"stroke"`: per stroke).
    #[serde(with = "JudgeDef")]
    pub judged_by: Judge,
    pub tolerances: Tolerances,
    pub summary: Summary,
    /// Sorted by config name.
    pub cases: Vec<CaseReport>,
}

impl Run {
    fn new(
        shard: Option<Shard>,
        judged_by: Judge,
        tolerances: Tolerances,
        mut cases: Vec<CaseReport>,
    ) -> Run {
        cases.sort_by(|a, b| a.config.cmp(&b.config));
        let count = |s: Status| cases.iter().filter(|c| c.status == s).count();
        let summary = Summary {
            cases: cases.len(),
            ok: count(Status::Ok),
            moved: count(Status::Moved),
            new: count(Status::New),
            missing: count(Status::Missing),
            failed: count(Status::Failed),
        };
        Run {
            format: RUN_FORMAT.into(),
            shard,
            judged_by,
            tolerances,
            summary,
            cases,
        }
    }

    /// Whether every case is within tolerance.
    pub fn passed(&self) -> bool {
        self.summary.ok == self.summary.cases
    }

    /// Parse a run or shard file's text (with the envelope of [`document`], or without it:
    /// written before the envelope).
    pub fn parse(text: &str) -> Result<Run, InverseError> {
        let body = document::body(text)?;
        let r: Run = serde_json::from_value(body)
            .or_else(|e| bad(format!("not a recovol regress output: {e}")))?;
        if r.format != RUN_FORMAT {
            return bad(format!("format {:?} is not {RUN_FORMAT:?}", r.format));
        }
        r.tolerances.validate()?;
        Ok(r)
    }
}

/// Compare one current result with its baseline.
///
/// The cycle's own fields (`steady_precharge_pa`, `cycle_time_s`) are compared where both
/// have them; one without the other (a baseline judged otherwise) is `changed`, NaN against
/// the number (a run is never compared with a baseline judged otherwise: [`run`] refuses).
pub fn compare(current: &CaseResult, baseline: &CaseResult, tol: &Tolerances) -> Vec<Moved> {
    let opt = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let either = |a: Option<f64>, b: Option<f64>| a.is_some() || b.is_some();
    // (field, baseline, current, allowed, sign: +1 higher is better, -1 lower is better, 0 neither)
    let fields = [
        (
            "savings",
            baseline.savings,
            current.savings,
            tol.savings,
            1.0,
        ),
        (
            "air_kg",
            baseline.air_kg,
            current.air_kg,
            tol.air_rel * baseline.air_kg.abs(),
            -1.0,
        ),
        (
            "x_stop_m",
            baseline.x_stop_m,
            current.x_stop_m,
            tol.x_stop_m,
            0.0,
        ),
        (
            "precharge_pa",
            baseline.precharge_pa,
            current.precharge_pa,
            tol.precharge_rel * baseline.precharge_pa.abs(),
            0.0,
        ),
        (
            "volume_m3",
            baseline.volume_m3,
            current.volume_m3,
            tol.volume_rel * baseline.volume_m3.abs(),
            0.0,
        ),
        (
            "switch_at_m",
            baseline.switch_at_m,
            current.switch_at_m,
            tol.switch_at_m,
            0.0,
        ),
        (
            "simulations",
            baseline.simulations as f64,
            current.simulations as f64,
            tol.simulations_rel * baseline.simulations as f64,
            -1.0,
        ),
    ];
    let cycle_fields = [
        (
            "steady_precharge_pa",
            baseline.steady_precharge_pa,
            current.steady_precharge_pa,
            tol.steady_precharge_rel * opt(baseline.steady_precharge_pa).abs(),
        ),
        (
            "cycle_time_s",
            baseline.cycle_time_s,
            current.cycle_time_s,
            tol.cycle_time_s,
        ),
    ]
    .into_iter()
    .filter(|(_, b, c, _)| either(*b, *c))
    .map(|(field, b, c, allowed)| (field, opt(b), opt(c), allowed, 0.0));
    fields
        .into_iter()
        .chain(cycle_fields)
        .filter_map(|(field, b, c, allowed, sign)| {
            let change = c - b;
            // NaN never compares within tolerance.
            if change.abs() <= allowed {
                return None;
            }
            let verdict = if sign * change > 0.0 {
                "improved"
            } else if sign * change < 0.0 {
                "regressed"
            } else {
                "changed"
            };
            Some(Moved {
                field: field.into(),
                baseline: b,
                current: c,
                change,
                allowed,
                verdict: verdict.into(),
            })
        })
        .collect()
}

/// A config of the folder: its file name and path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigFile {
    pub name: String,
    pub path: PathBuf,
}

/// The `*.toml` files of `dir` (not its subfolders), sorted by file name.
pub fn discover(dir: &Path) -> Result<Vec<ConfigFile>, InverseError> {
    let entries = std::fs::read_dir(dir).or_else(|e| {
        bad(format!(
            "cannot read the configs folder {}: {e}",
            dir.display()
        ))
    })?;
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry.or_else(|e| {
            bad(format!(
                "cannot read the configs folder {}: {e}",
                dir.display()
            ))
        })?;
        let path = entry.path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") || !path.is_file() {
            continue;
        }
        let Some(name) = path
            .file_name()
            .and_then(|n| n.to_str())
            .map(str::to_string)
        else {
            return bad(format!(
                "config file name {} is not UTF-8: rename it",
                path.display()
            ));
        };
        out.push(ConfigFile { name, path });
    }
    if out.is_empty() {
        return bad(format!(
            "the configs folder {} has no *.toml configs",
            dir.display()
        ));
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// Load one config and set up its design problem (at its own mass).
fn problem_of(c: &ConfigFile) -> Result<DesignProblem, InverseError> {
    let params =
        config::load(&c.path, &[]).or_else(|e| bad(format!("config {}: {e}", c.path.display())))?;
    let mass = params.machine.mass_kg;
    DesignProblem::new(params, Payload::Single(mass))
        .or_else(|e| bad(format!("config {}: {e}", c.path.display())))
}

/// Optimise one problem; a failure is the case's (the config loaded, so the run goes on).
fn optimise(problem: &DesignProblem) -> Result<CaseResult, String> {
    // Regress compares the design, not x_stop's interval: not computed.
    let r = Optimizer::default()
        .with_interval(None)
        .optimize(problem)
        .map_err(|e| format!("optimisation failed: {e}"))?;
    case_of(&r, problem.judge())
}

/// What is compared of an optimum judged by `judge`; an optimum whose nominal run did not
/// complete (or has a non-finite figure) is a failure, said as such.
fn case_of(r: &DesignResult, judge: Judge) -> Result<CaseResult, String> {
    let x_stop_m = match &r.x_stop_m {
        StopCoordinates::One(x) => *x,
        StopCoordinates::Each(xs) => xs[xs.len() / 2],
    };
    let out = match judge {
        Judge::Stroke => CaseResult {
            savings: r.savings,
            air_kg: r.supply_air_kg + r.precharge_air_kg,
            x_stop_m,
            precharge_pa: r.settings.precharge_pa,
            volume_m3: r.settings.volume_m3,
            switch_at_m: r.settings.switch_at_m,
            simulations: r.simulations as u64,
            steady_precharge_pa: None,
            cycle_time_s: None,
        },
        Judge::Cycle => {
            let Some(c) = &r.steady else {
                return Err("the optimum judged by the steady cycle has no steady cycle".into());
            };
            let cr = &c.result;
            let (Some(savings), Some(cycle_time_s)) = (cr.savings, cr.cycle_time_s) else {
                return Err(format!(
                    "the optimum's steady cycle did not complete: the cycle iteration from the \
                     configured state ended after {} cycle(s) in `{}` (precharge {:.0} Pa, \
                     volume {:.4e} m3, switch at {:.6} m), so it has no cycle savings",
                    c.cycles,
                    serde_json::to_value(cr.outcome)
                        .ok()
                        .and_then(|v| v.as_str().map(str::to_string))
                        .unwrap_or_else(|| format!("{:?}", cr.outcome)),
                    r.settings.precharge_pa,
                    r.settings.volume_m3,
                    r.settings.switch_at_m,
                ));
            };
            CaseResult {
                savings,
                air_kg: cr.air.total_kg,
                x_stop_m,
                precharge_pa: r.settings.precharge_pa,
                volume_m3: r.settings.volume_m3,
                switch_at_m: r.settings.switch_at_m,
                simulations: r.simulations as u64,
                steady_precharge_pa: Some(cr.precharge_pa),
                cycle_time_s: Some(cycle_time_s),
            }
        }
    };
    let finite = [
        out.savings,
        out.air_kg,
        out.x_stop_m,
        out.precharge_pa,
        out.volume_m3,
        out.switch_at_m,
    ]
    .into_iter()
    .chain(out.steady_precharge_pa)
    .chain(out.cycle_time_s)
    .all(f64::is_finite);
    if !finite {
        return Err(format!("the optimum has a non-finite value: {out:?}"));
    }
    Ok(out)
}

/// Optimise the configs of `dir` (only `shard`'s share when given) in parallel, each judged by
/// `judge`, and compare them with `baseline` (None: every case is new, as for a first
/// `--update`).
///
/// A baseline judged otherwise than `judge` is bad input (its savings are another quantity).
/// Every config of the share is loaded first: one that does not load, or lacks `[design]`, is
/// bad input and stops the run before any optimisation.
pub fn run(
    dir: &Path,
    baseline: Option<&Baseline>,
    tolerances: Tolerances,
    shard: Option<Shard>,
    judge: Judge,
) -> Result<Run, InverseError> {
    tolerances.validate()?;
    if let Some(b) = baseline.filter(|b| b.judged_by != judge) {
        return bad(format!(
            "the baseline was judged by {} but this run is judged by {}: compare like with \
             like ({} --stroke-only), or rewrite the baseline with --update",
            judged_by_text(b.judged_by),
            judged_by_text(judge),
            if b.judged_by == Judge::Stroke {
                "add"
            } else {
                "drop"
            },
        ));
    }
    let files: Vec<ConfigFile> = discover(dir)?
        .into_iter()
        .filter(|c| shard.is_none_or(|s| s.holds(&c.name)))
        .collect();
    let problems: Vec<(String, DesignProblem)> = files
        .iter()
        .map(|c| Ok((c.name.clone(), problem_of(c)?.with_judge(judge))))
        .collect::<Result<_, InverseError>>()?;
    let mut cases: Vec<CaseReport> = problems
        .par_iter()
        .map(|(name, problem)| {
            let base = baseline.and_then(|b| b.get(name)).copied();
            report(name.clone(), optimise(problem), base, &tolerances)
        })
        .collect();
    if let Some(b) = baseline {
        let present: BTreeSet<&str> = files.iter().map(|c| c.name.as_str()).collect();
        for c in &b.cases {
            if !present.contains(c.config.as_str()) && shard.is_none_or(|s| s.holds(&c.config)) {
                cases.push(CaseReport {
                    config: c.config.clone(),
                    status: Status::Missing,
                    current: None,
                    baseline: Some(c.result),
                    moved: Vec::new(),
                    error: None,
                });
            }
        }
    }
    Ok(Run::new(shard, judge, tolerances, cases))
}

fn report(
    config: String,
    current: Result<CaseResult, String>,
    baseline: Option<CaseResult>,
    tol: &Tolerances,
) -> CaseReport {
    match (current, baseline) {
        (Err(error), baseline) => CaseReport {
            config,
            status: Status::Failed,
            current: None,
            baseline,
            moved: Vec::new(),
            error: Some(error),
        },
        (Ok(cur), None) => CaseReport {
            config,
            status: Status::New,
            current: Some(cur),
            baseline: None,
            moved: Vec::new(),
            error: None,
        },
        (Ok(cur), Some(b)) => {
            let moved = compare(&cur, &b, tol);
            CaseReport {
                config,
                status: if moved.is_empty() {
                    Status::Ok
                } else {
                    Status::Moved
                },
                current: Some(cur),
                baseline: Some(b),
                moved,
                error: None,
            }
        }
    }
}

/// Join shard outputs (each with its `shard`) into the run the unsharded command gives.
/// `names` label the inputs in messages (file names).
pub fn merge(shards: &[(String, Run)]) -> Result<Run, InverseError> {
    let Some((first_name, first)) = shards.first() else {
        return bad("regress merge needs at least one shard output".into());
    };
    let mut seen = BTreeSet::new();
    let Some(s0) = first.shard else {
        return bad(format!(
            "{first_name} is not a shard output (no `shard`): it was written without --shard"
        ));
    };
    let count = s0.count;
    let mut cases: Vec<CaseReport> = Vec::new();
    for (name, r) in shards {
        let Some(s) = r.shard else {
            return bad(format!(
                "{name} is not a shard output (no `shard`): it was written without --shard"
            ));
        };
        if s.count != count {
            return bad(format!(
                "{name} is shard {}/{} but {first_name} is of {count}: merge shards of one split",
                s.index, s.count
            ));
        }
        if !seen.insert(s.index) {
            return bad(format!("shard {}/{count} is given twice ({name})", s.index));
        }
        if r.tolerances != first.tolerances {
            return bad(format!(
                "{name} was compared with other tolerances than {first_name}: rerun the shards alike"
            ));
        }
        if r.judged_by != first.judged_by {
            return bad(format!(
                "{name} was judged by {} but {first_name} by {}: rerun the shards alike",
                judged_by_text(r.judged_by),
                judged_by_text(first.judged_by)
            ));
        }
        for c in &r.cases {
            if !s.holds(&c.config) {
                return bad(format!(
                    "{name}: config {} does not belong to shard {}/{count}",
                    c.config, s.index
                ));
            }
        }
        cases.extend(r.cases.iter().cloned());
    }
    let absent: Vec<String> = (1..=count)
        .filter(|i| !seen.contains(i))
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !absent.is_empty() {
        return bad(format!(
            "shard output missing for {}: merge needs every shard",
            absent.join(", ")
        ));
    }
    Ok(Run::new(None, first.judged_by, first.tolerances, cases))
}

#[cfg(test)]
mod tests;
