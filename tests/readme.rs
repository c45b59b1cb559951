//! The README's figures cannot drift from what the commands print: every fenced block that
//! follows a line `<!-- output of: recovol ARGS -->` is the output of that command, run here
//! from the repository root and compared line by line. A README line ending in `...` matches
//! any output line that starts with the text before it (for the figures that vary from run to
//! run, such as times). `RECOVOL_BLESS=1` rewrites the quoted blocks from the commands.

use std::path::PathBuf;

use crate::support::recovol;

const MARKER: &str = "<!-- output of: recovol ";

/// One checked block: the command's arguments and the lines the README shows.
struct Quoted {
    line: usize,
    args: Vec<String>,
    lines: Vec<String>,
}

fn quoted_blocks(readme: &str) -> Vec<Quoted> {
    let lines: Vec<&str> = readme.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let Some(rest) = l.trim().strip_prefix(MARKER) else {
            continue;
        };
        let args = rest
            .strip_suffix("-->")
            .unwrap_or_else(|| panic!("README line {}: marker not closed", i + 1))
            .split_whitespace()
            .map(str::to_string)
            .collect();
        let fence = lines[i + 1..]
            .iter()
            .position(|l| l.starts_with("```"))
            .unwrap_or_else(|| panic!("README line {}: no block after the marker", i + 1));
        let start = i + 1 + fence + 1;
        let len = lines[start..]
            .iter()
            .position(|l| l.starts_with("```"))
            .unwrap_or_else(|| panic!("README line {}: block not closed", start));
        let block = lines[start..start + len]
            .iter()
            .map(|l| l.to_string())
            .collect();
        out.push(Quoted {
            line: i + 1,
            args,
            lines: block,
        });
    }
    out
}

fn matches(quoted: &str, actual: &str) -> bool {
    match quoted.strip_suffix("...") {
        Some(prefix) => actual.trim_end().starts_with(prefix.trim_end()),
        None => quoted.trim_end() == actual.trim_end(),
    }
}

#[test]
fn every_quoted_output_is_what_the_command_prints() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let blocks = quoted_blocks(&readme);
    assert!(
        blocks.len() >= 2,
        "the README quotes {} command outputs; expected the main job's and the calibration's",
        blocks.len()
    );
    let bless = std::env::var_os("RECOVOL_BLESS").is_some();
    let mut blessed = readme.clone();
    for q in blocks {
        let out = recovol().current_dir(&root).args(&q.args).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let actual: Vec<&str> = stdout.lines().chain(stderr.lines()).collect();
        assert!(
            out.status.success(),
            "README line {}: recovol {:?} failed: {stderr}",
            q.line,
            q.args
        );
        if bless {
            let old = q.lines.join("\n");
            let new: Vec<String> = actual
                .iter()
                .zip(q.lines.iter().map(Some).chain(std::iter::repeat(None)))
                .map(|(a, w)| match w {
                    Some(w) if w.ends_with("...") && matches(w, a) => w.clone(),
                    _ => a.to_string(),
                })
                .collect();
            blessed = blessed.replacen(&old, &new.join("\n"), 1);
            continue;
        }
        for (k, want) in q.lines.iter().enumerate() {
            let got = actual.get(k).copied().unwrap_or("<no line>");
            assert!(
                matches(want, got),
                "README line {} (recovol {}), output line {}:\n  README: {want}\n  prints: {got}\n\
                 (the command printed:\n{stdout}{stderr})",
                q.line,
                q.args.join(" "),
                k + 1
            );
        }
        assert_eq!(
            q.lines.len(),
            actual.len(),
            "README line {}: the README quotes {} lines, recovol {} prints {}",
            q.line,
            q.lines.len(),
            q.args.join(" "),
            actual.len()
        );
    }
    if bless {
        std::fs::write(root.join("README.md"), blessed).unwrap();
    }
}

/// The comparison table of the cycle against the single stroke quotes only figures the checked
/// outputs print: every number with a unit in its rows appears in one of the quoted blocks.
#[test]
fn the_comparison_table_quotes_checked_figures() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let quoted: String = quoted_blocks(&readme)
        .iter()
        .flat_map(|q| q.lines.iter().map(|l| format!("{l}\n")))
        .collect();
    let start = readme
        .find("### The cycle against the single stroke")
        .expect("the comparison section");
    let rows: Vec<&str> = readme[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .collect();
    assert!(rows.len() >= 4, "{rows:?}");
    let mut checked = 0;
    for row in rows {
        let words: Vec<&str> = row
            .split(['|', ',', '(', ':'])
            .flat_map(|cell| cell.split_whitespace())
            .collect();
        for w in words.windows(2) {
            let number = w[0].parse::<f64>().is_ok() && w[0].contains('.');
            if number && ["cm3", "mm", "kPa", "g", "%"].contains(&w[1]) {
                let figure = format!("{} {}", w[0], w[1]);
                assert!(
                    quoted.contains(&figure),
                    "`{figure}` (in `{row}`) is in no checked output"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 10, "only {checked} figures checked");
}
