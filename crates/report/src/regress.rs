//! The regression run's table for people (`recovol regress`); the run itself is
//! `recovol_inverse::studies::regress`.

use recovol_inverse::judge::Judge;
use recovol_inverse::studies::regress::{judged_by_text, Moved, Run, Status};

/// What moved, as a table for people (one line per case that is ok, one per moved field),
/// under a line that says what the designs were judged by and so what `savings` and `air_kg`
/// are (per steady cycle, or per stroke).
pub fn table(run: &Run) -> String {
    let mut rows: Vec<[String; 7]> = vec![[
        "config".into(),
        "status".into(),
        "field".into(),
        "baseline".into(),
        "current".into(),
        "change".into(),
        "allowed".into(),
    ]];
    for c in &run.cases {
        let st = c.status.as_str().to_string();
        match c.status {
            Status::Moved => {
                for (k, m) in c.moved.iter().enumerate() {
                    let (b, cur, ch, al) = show(m);
                    rows.push([
                        if k == 0 {
                            c.config.clone()
                        } else {
                            String::new()
                        },
                        if k == 0 { st.clone() } else { String::new() },
                        format!("{} ({})", m.field, m.verdict),
                        b,
                        cur,
                        ch,
                        al,
                    ]);
                }
            }
            Status::Failed => rows.push([
                c.config.clone(),
                st,
                c.error.clone().unwrap_or_default(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ]),
            Status::New => rows.push([
                c.config.clone(),
                st,
                "not in the baseline".into(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ]),
            Status::Missing => rows.push([
                c.config.clone(),
                st,
                "in the baseline, not in the folder".into(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ]),
            Status::Ok => rows.push([
                c.config.clone(),
                st,
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            ]),
        }
    }
    let widths: Vec<usize> = (0..7)
        .map(|k| rows.iter().map(|r| r[k].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = format!(
        "judged by {}: savings and air_kg {}\n",
        judged_by_text(run.judged_by),
        match run.judged_by {
            Judge::Cycle => "per steady cycle (against the conventional cycle)",
            Judge::Stroke => "per stroke (against the conventional stroke)",
        }
    );
    for r in &rows {
        let mut line = String::new();
        for (k, cell) in r.iter().enumerate() {
            if k > 0 {
                line.push_str("  ");
            }
            // Text columns left, numbers right.
            if k < 3 {
                line.push_str(&format!("{cell:<w$}", w = widths[k]));
            } else {
                line.push_str(&format!("{cell:>w$}", w = widths[k]));
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    let s = &run.summary;
    out.push_str(&format!(
        "{} configs: {} ok, {} moved, {} new, {} missing, {} failed\n",
        s.cases, s.ok, s.moved, s.new, s.missing, s.failed
    ));
    out
}

/// A moved field's numbers in its display unit.
fn show(m: &Moved) -> (String, String, String, String) {
    let (scale, prec, unit) = match m.field.as_str() {
        "savings" => (100.0, 2, " %"),
        "air_kg" => (1e3, 4, " g"),
        "x_stop_m" | "switch_at_m" => (1e3, 3, " mm"),
        "precharge_pa" | "steady_precharge_pa" => (1e-3, 2, " kPa"),
        "volume_m3" => (1e6, 2, " cm3"),
        "cycle_time_s" => (1.0, 3, " s"),
        _ => (1.0, 0, ""),
    };
    // A change of savings is in percentage points.
    let dunit = if m.field == "savings" { " pp" } else { unit };
    let f = |v: f64| format!("{:.prec$}{unit}", v * scale);
    (
        f(m.baseline),
        f(m.current),
        format!("{:+.prec$}{dunit}", m.change * scale),
        format!("{:.prec$}{dunit}", m.allowed * scale),
    )
}
