//! Nightly regression (`recovol regress`; its table is `recovol_report::regress`): optimise every `*.toml` config of a folder (each with
//! its own `[design]`, at its own `machine.mass`), compare each answer with a baseline file,
//! and say what moved.
//!
//! * Compared, each with a tolerance: `savings` (absolute, a fraction), `x_stop_m` (absolute, m),
//!   the chosen `precharge_pa` and `volume_m3` (relative), `switch_at_m` (absolute, m) and the
//!   `simulations` count (relative). A field is out of tolerance when |current - baseline|
//!   exceeds its tolerance (strictly: a zero tolerance demands equality). Any field out of
//!   tolerance fails the case, improvements included, so a baseline only ever changes through
//!   a deliberate `--update`.
//! * The baseline file ([`Baseline`]) holds the tolerances and one entry per config, sorted by
//!   file name; nothing in it depends on the time, the machine or the thread count, and floats
//!   are written by serde_json (shortest round-trip form), so the same inputs give the same bytes.
//! * Shards: `I/N` (1-based) takes the configs whose FNV-1a hash of the file name, mod N, is
//!   I - 1: a partition that depends on the name alone, so adding a config moves no other.
//!   A shard's [`Run`] carries its `shard`; [`merge`] checks that shards 1..N are all there
//!   once, with the same tolerances, and joins them into the run the unsharded command gives,
//!   byte for byte once serialised.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::design::{DesignProblem, Optimizer, Payload, StopCoordinates};
use crate::error::InverseError;
use recovol_model::config;

/// `format` of a baseline file.
pub const BASELINE_FORMAT: &str = "recovol-regress-baseline/1";
/// `format` of a run (and of a shard's output).
pub const RUN_FORMAT: &str = "recovol-regress-run/1";

/// What goes wrong before any comparison is always the caller's input (exit 2).
fn bad<T>(msg: String) -> Result<T, InverseError> {
    Err(InverseError::BadInput(msg))
}

/// How far each compared field may move before the case fails.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tolerances {
    /// Savings, absolute, as a fraction of the baseline air (0.002 = 0.2 percentage points).
    pub savings: f64,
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
}

impl Default for Tolerances {
    /// The optimiser states its air to 0.2 % and solves x_stop to 1 um; the settings along the
    /// flat valley of the air cost move more than the air does, hence the looser settings.
    fn default() -> Self {
        Tolerances {
            savings: 0.002,
            x_stop_m: 2e-4,
            precharge_rel: 0.01,
            volume_rel: 0.01,
            switch_at_m: 5e-4,
            simulations_rel: 0.10,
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

    fn named(&self) -> [(&'static str, f64); 6] {
        [
            ("savings", self.savings),
            ("x_stop_m", self.x_stop_m),
            ("precharge_rel", self.precharge_rel),
            ("volume_rel", self.volume_rel),
            ("switch_at_m", self.switch_at_m),
            ("simulations_rel", self.simulations_rel),
        ]
    }
}

/// Overrides of single tolerances (from flags); None keeps the baseline's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ToleranceOverrides {
    pub savings: Option<f64>,
    pub x_stop_m: Option<f64>,
    pub precharge_rel: Option<f64>,
    pub volume_rel: Option<f64>,
    pub switch_at_m: Option<f64>,
    pub simulations_rel: Option<f64>,
}

impl ToleranceOverrides {
    /// `base` with these overrides applied, validated.
    pub fn apply(&self, base: Tolerances) -> Result<Tolerances, InverseError> {
        let t = Tolerances {
            savings: self.savings.unwrap_or(base.savings),
            x_stop_m: self.x_stop_m.unwrap_or(base.x_stop_m),
            precharge_rel: self.precharge_rel.unwrap_or(base.precharge_rel),
            volume_rel: self.volume_rel.unwrap_or(base.volume_rel),
            switch_at_m: self.switch_at_m.unwrap_or(base.switch_at_m),
            simulations_rel: self.simulations_rel.unwrap_or(base.simulations_rel),
        };
        t.validate()?;
        Ok(t)
    }
}

/// What is compared of one config's optimisation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseResult {
    pub savings: f64,
    pub x_stop_m: f64,
    pub precharge_pa: f64,
    pub volume_m3: f64,
    pub switch_at_m: f64,
    pub simulations: u64,
}

/// One baseline entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineCase {
    /// The config's file name.
    pub config: String,
    #[serde(flatten)]
    pub result: CaseResult,
}

/// The baseline file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    pub format: String,
    #[serde(default)]
    pub tolerances: Tolerances,
    /// Sorted by config name.
    pub cases: Vec<BaselineCase>,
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
        Self::parse(&text)
            .map_err(|e| InverseError::BadInput(format!("baseline {}: {e}", path.display())))
    }

    /// Parse and check a baseline's text.
    pub fn parse(text: &str) -> Result<Baseline, InverseError> {
        let mut b: Baseline = serde_json::from_str(text)
            .or_else(|e| bad(format!("not a valid baseline file: {e}")))?;
        if b.format != BASELINE_FORMAT {
            return bad(format!("format {:?} is not {BASELINE_FORMAT:?}", b.format));
        }
        b.tolerances.validate()?;
        b.cases.sort_by(|a, c| a.config.cmp(&c.config));
        if let Some(w) = b.cases.windows(2).find(|w| w[0].config == w[1].config) {
            return bad(format!("config {} appears twice", w[0].config));
        }
        Ok(b)
    }

    /// The baseline a run's current results make, with the run's tolerances. Fails when a case
    /// has no result (failed) or only a baseline (missing is dropped: the config is gone).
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Moved {
    /// `savings`, `x_stop_m`, `precharge_pa`, `volume_m3`, `switch_at_m` or `simulations`.
    pub field: String,
    pub baseline: f64,
    pub current: f64,
    /// current - baseline.
    pub change: f64,
    /// The allowed |change| in the field's unit (a relative tolerance times the baseline).
    pub allowed: f64,
    /// `regressed` (less savings, more simulations), `improved` (the opposite) or `changed`.
    pub verdict: String,
}

/// One config's comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    pub format: String,
    /// Present in a shard's output only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    pub tolerances: Tolerances,
    pub summary: Summary,
    /// Sorted by config name.
    pub cases: Vec<CaseReport>,
}

impl Run {
    fn new(shard: Option<Shard>, tolerances: Tolerances, mut cases: Vec<CaseReport>) -> Run {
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
            tolerances,
            summary,
            cases,
        }
    }

    /// Whether every case is within tolerance.
    pub fn passed(&self) -> bool {
        self.summary.ok == self.summary.cases
    }

    /// Parse a run or shard file's text.
    pub fn parse(text: &str) -> Result<Run, InverseError> {
        let r: Run = serde_json::from_str(text)
            .or_else(|e| bad(format!("not a recovol regress output: {e}")))?;
        if r.format != RUN_FORMAT {
            return bad(format!("format {:?} is not {RUN_FORMAT:?}", r.format));
        }
        r.tolerances.validate()?;
        Ok(r)
    }
}

/// Compare one current result with its baseline.
pub fn compare(current: &CaseResult, baseline: &CaseResult, tol: &Tolerances) -> Vec<Moved> {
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
    fields
        .into_iter()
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
    let r = Optimizer::default()
        .optimize(problem)
        .map_err(|e| format!("optimisation failed: {e}"))?;
    let x_stop_m = match r.x_stop_m {
        StopCoordinates::One(x) => x,
        StopCoordinates::Each(xs) => xs[xs.len() / 2],
    };
    let out = CaseResult {
        savings: r.savings,
        x_stop_m,
        precharge_pa: r.settings.precharge_pa,
        volume_m3: r.settings.volume_m3,
        switch_at_m: r.settings.switch_at_m,
        simulations: r.simulations as u64,
    };
    if ![
        out.savings,
        out.x_stop_m,
        out.precharge_pa,
        out.volume_m3,
        out.switch_at_m,
    ]
    .iter()
    .all(|v| v.is_finite())
    {
        return Err(format!("the optimum has a non-finite value: {out:?}"));
    }
    Ok(out)
}

/// Optimise the configs of `dir` (only `shard`'s share when given) in parallel and compare
/// them with `baseline` (None: every case is new, as for a first `--update`).
///
/// Every config of the share is loaded first: one that does not load, or lacks `[design]`, is
/// bad input and stops the run before any optimisation.
pub fn run(
    dir: &Path,
    baseline: Option<&Baseline>,
    tolerances: Tolerances,
    shard: Option<Shard>,
) -> Result<Run, InverseError> {
    tolerances.validate()?;
    let files: Vec<ConfigFile> = discover(dir)?
        .into_iter()
        .filter(|c| shard.is_none_or(|s| s.holds(&c.name)))
        .collect();
    let problems: Vec<(String, DesignProblem)> = files
        .iter()
        .map(|c| Ok((c.name.clone(), problem_of(c)?)))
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
    Ok(Run::new(shard, tolerances, cases))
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
    Ok(Run::new(None, first.tolerances, cases))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case() -> CaseResult {
        CaseResult {
            savings: 0.7,
            x_stop_m: 0.4,
            precharge_pa: 2e5,
            volume_m3: 3e-4,
            switch_at_m: 0.005,
            simulations: 1000,
        }
    }

    #[test]
    fn shard_parse_and_partition() {
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
        for bad in ["0/3", "4/3", "1/0", "x/2", "3", ""] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        // Every name lands in exactly one shard.
        for name in ["a.toml", "alur-1500.toml", "zz.toml"] {
            let n = (1..=4)
                .filter(|&i| Shard { index: i, count: 4 }.holds(name))
                .count();
            assert_eq!(n, 1);
        }
        // FNV-1a of the empty string is the offset basis.
        assert_eq!(shard_of("", 7), (0xcbf2_9ce4_8422_2325u64 % 7) as usize + 1);
    }

    #[test]
    fn compare_names_what_moved() {
        let t = Tolerances::default();
        assert!(compare(&case(), &case(), &t).is_empty());
        let mut c = case();
        c.savings -= 0.01;
        c.simulations = 1200;
        let m = compare(&c, &case(), &t);
        let names: Vec<_> = m
            .iter()
            .map(|m| (m.field.as_str(), m.verdict.as_str()))
            .collect();
        assert_eq!(
            names,
            vec![("savings", "regressed"), ("simulations", "regressed")]
        );
        let mut c = case();
        c.precharge_pa *= 1.005; // within 1 %
        c.switch_at_m += 0.001;
        let m = compare(&c, &case(), &t);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].field, "switch_at_m");
        assert_eq!(m[0].verdict, "changed");
        let mut c = case();
        c.x_stop_m = f64::NAN;
        assert_eq!(compare(&c, &case(), &t)[0].field, "x_stop_m");
    }

    #[test]
    fn baseline_round_trips_and_refuses_bad_files() {
        let b = Baseline {
            format: BASELINE_FORMAT.into(),
            tolerances: Tolerances::default(),
            cases: vec![BaselineCase {
                config: "a.toml".into(),
                result: case(),
            }],
        };
        let text = serde_json::to_string_pretty(&b).unwrap();
        assert_eq!(Baseline::parse(&text).unwrap(), b);
        assert!(Baseline::parse("{}").is_err());
        assert!(Baseline::parse(&text.replace("baseline/1", "baseline/9")).is_err());
        let partial = r#"{"format": "recovol-regress-baseline/1", "tolerances": {"savings": 0.01}, "cases": []}"#;
        let p = Baseline::parse(partial).unwrap();
        assert_eq!(p.tolerances.savings, 0.01);
        assert_eq!(p.tolerances.x_stop_m, Tolerances::default().x_stop_m);
        let negative = partial.replace("0.01", "-1");
        assert!(Baseline::parse(&negative).is_err());
    }

    #[test]
    fn merge_needs_every_shard_once() {
        let t = Tolerances::default();
        let names = ["a.toml", "b.toml", "c.toml", "d.toml", "e.toml"];
        let shard_run = |i: usize| {
            let s = Shard { index: i, count: 2 };
            let cases = names
                .iter()
                .filter(|n| s.holds(n))
                .map(|n| report(n.to_string(), Ok(case()), Some(case()), &t))
                .collect();
            Run::new(Some(s), t, cases)
        };
        let all = Run::new(
            None,
            t,
            names
                .iter()
                .map(|n| report(n.to_string(), Ok(case()), Some(case()), &t))
                .collect(),
        );
        let merged = merge(&[("2".into(), shard_run(2)), ("1".into(), shard_run(1))]).unwrap();
        assert_eq!(merged, all);
        assert!(merge(&[("1".into(), shard_run(1))]).is_err());
        assert!(merge(&[("1".into(), shard_run(1)), ("1b".into(), shard_run(1))]).is_err());
        assert!(merge(&[("all".into(), all.clone())]).is_err());
    }
}
