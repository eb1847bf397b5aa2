//! The outputs of an evaluation in one folder: per scenario a CSV time series and its figures,
//! the figures over all scenarios, the metrics as CSV and Markdown, and a one-page HTML report
//! (`index.html`) that shows every figure with the metrics table, and the tracking comparison of
//! the decomposed and the full controllers (`comparison.md` and its figure).

use crate::Evaluation;
use crate::comparison::{self, Comparison};
use crate::error::{Error, Result};
use crate::metrics::{Clearance, Metrics, Violations};
use crate::plots;
use crate::scenario::Timing;
use nmpc_ocp::ExecutionMode;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The columns of the metrics table: header and the cell of one evaluation.
type Column = (&'static str, fn(&Evaluation) -> String);

pub(crate) fn mm(v: f64) -> String {
    // `+ 0.0`: no "-0.000" (an empty sum is -0.0).
    format!("{:.3}", v * 1e3 + 0.0)
}

fn clearance(c: &Option<Clearance>) -> String {
    c.as_ref().map_or("–".into(), |c| {
        format!("{:.1} ({}, {:.2} s)", c.value * 1e3, c.obstacle, c.t)
    })
}

fn violations(v: &Violations, scale: f64) -> String {
    if v.count == 0 {
        "0".into()
    } else {
        format!("{} ({:.3})", v.count, v.worst * scale)
    }
}

pub(crate) fn verdict(m: &Metrics) -> String {
    if m.passed() { "pass".into() } else { "FAIL".into() }
}

const COLUMNS: [Column; 17] = [
    ("scenario", |e| e.scenario.name.clone()),
    ("verdict", |e| verdict(&e.metrics)),
    ("timing, mode", |e| {
        let rt = e.metrics.real_time;
        let timing = match rt.timing {
            Timing::RealTime => "real time",
            Timing::Deterministic => "deterministic",
        };
        let mode = match rt.mode {
            ExecutionMode::Synchronous => "synchronous",
            ExecutionMode::Background => "background",
        };
        format!("{timing}, {mode}")
    }),
    ("misses / fallback cycles / stops; worst reaction (ms)", |e| {
        let rt = e.metrics.real_time;
        format!(
            "{} / {} / {}; {:.0}",
            e.metrics.solves.misses,
            rt.fallback_cycles,
            rt.stops,
            rt.worst_reaction * 1e3
        )
    }),
    ("pos. error max / RMS (mm)", |e| {
        format!(
            "{} / {}",
            mm(e.metrics.position_error_max),
            mm(e.metrics.position_error_rms)
        )
    }),
    ("pos. error final (mm)", |e| mm(e.metrics.position_error_final)),
    ("orient. error max / final", |e| {
        format!(
            "{:.2e} / {:.2e}",
            e.metrics.orientation_error_max, e.metrics.orientation_error_final
        )
    }),
    ("min clearance wrist, widened (mm)", |e| {
        clearance(&e.metrics.wrist_clearance)
    }),
    ("min clearance tool tip (mm)", |e| clearance(&e.metrics.tool_clearance)),
    ("joint limits: pos. (rad) / rates (x limit)", |e| {
        format!(
            "{} / {}",
            violations(&e.metrics.joint_positions, 1.0),
            violations(&e.metrics.joint_rates, 1.0)
        )
    }),
    ("band (mm)", |e| violations(&e.metrics.band, 1e3)),
    ("spheres / collisions (mm)", |e| {
        format!(
            "{} / {}",
            violations(&e.metrics.spheres, 1e3),
            violations(&e.metrics.collisions, 1e3)
        )
    }),
    ("v / a / j use", |e| {
        let u = e.metrics.limit_use;
        format!("{:.2} / {:.2} / {:.2}", u.velocity, u.acceleration, u.jerk)
    }),
    ("arrival (s)", |e| {
        e.metrics
            .arrival_time
            .map_or("not reached".into(), |t| format!("{t:.3}"))
    }),
    ("solves (failed)", |e| {
        format!("{} ({})", e.metrics.solves.count, e.metrics.solves.failed)
    }),
    ("solve ms: mean ± σ, p99, max; misses", |e| {
        let s = e.metrics.solves;
        format!(
            "{:.2} ± {:.2}, {:.2}, {:.2}; {} > {:.0} ms",
            s.mean * 1e3,
            s.std_dev * 1e3,
            s.p99 * 1e3,
            s.max * 1e3,
            s.misses,
            s.deadline * 1e3
        )
    }),
    ("step() ms: median, p99, max; over the cycle", |e| {
        let s = e.metrics.real_time.steps;
        format!(
            "{:.2}, {:.2}, {:.2}; {} of {} > {:.0} ms",
            s.median * 1e3,
            s.p99 * 1e3,
            s.max * 1e3,
            s.over_cycle,
            s.count,
            s.cycle * 1e3
        )
    }),
];

/// The metrics table in Markdown.
pub fn markdown_table(evaluations: &[Evaluation]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "| {} |", COLUMNS.map(|c| c.0).join(" | "));
    let _ = writeln!(out, "|{}", "---|".repeat(COLUMNS.len()));
    for e in evaluations {
        let _ = writeln!(out, "| {} |", COLUMNS.map(|c| c.1(e)).join(" | "));
    }
    out
}

/// The summary table for a terminal: one block per scenario, one metric per line.
pub fn text_summary(evaluations: &[Evaluation]) -> String {
    let mut out = String::new();
    let width = COLUMNS.iter().map(|c| c.0.chars().count()).max().unwrap_or(0);
    for e in evaluations {
        for (name, cell) in COLUMNS {
            let _ = writeln!(out, "  {name:<width$}  {}", cell(e));
        }
        for f in e.metrics.failures() {
            let _ = writeln!(out, "  {:<width$}  {f}", "failure");
        }
        out.push('\n');
    }
    out
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The comparison section of the report: the table, the failures of the runs that fail, the
/// figure.
fn comparison_html(dir: &Path, comparisons: &[Comparison]) -> Result<String> {
    if comparisons.is_empty() {
        return Ok(String::new());
    }
    let figure = plots::comparison(dir, comparisons)?;
    write_file(&dir.join("comparison.md"), &comparison::markdown_table(comparisons))?;
    let mut html = String::from(
        "<h2 id=\"comparison\">Tracking: decomposed vs. full 6-DOF NMPC</h2>\n<p>The same scenarios run \
         closed loop by the decomposed NMPC and by both full baselines (<code>controller.nmpc = \"full\"</code>: \
         the paper's full system, <code>ocp.formulation = \"differential\"</code>, states [p_e, ξ, q] of eq. (4); \
         the direct one, states q), every other setting the scenario's, in this run. Informative: the \
         evaluation's verdict is that of the decomposed scenarios above. Also as \
         <a href=\"comparison.md\">Markdown</a>.</p>\n<table>\n<tr>",
    );
    for name in comparison::headers() {
        let _ = write!(html, "<th>{}</th>", escape(name));
    }
    html.push_str("</tr>\n");
    for row in comparison::rows(comparisons) {
        let class = if row.get(2).is_some_and(|v| v == "pass") {
            "pass"
        } else {
            "fail"
        };
        let _ = write!(html, "<tr class=\"{class} comparison\">");
        for cell in row {
            let _ = write!(html, "<td>{}</td>", escape(&cell));
        }
        html.push_str("</tr>\n");
    }
    html.push_str("</table>\n<ul>\n");
    for c in comparisons {
        for (k, e) in &c.runs {
            for f in e.metrics.failures() {
                let _ = writeln!(html, "<li>{} / {}: {}</li>", escape(c.name()), k.label(), escape(&f));
            }
        }
    }
    html.push_str("</ul>\n");
    let _ = writeln!(
        html,
        "<a href=\"{0}\"><img src=\"{0}\" alt=\"{0}\"></a>",
        figure[0]
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    );
    Ok(html)
}

/// Writes every output of `evaluations` and `comparisons` into `dir` (created if needed);
/// returns the path of the HTML report. `command` is the command line that produced them,
/// printed in the report.
///
/// # Errors
/// [`Error::Write`].
pub fn write(dir: &Path, evaluations: &[Evaluation], comparisons: &[Comparison], command: &str) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Write {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let file_name = |p: &PathBuf| {
        p.file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    };
    let mut sections = String::new();
    for e in evaluations {
        let name = &e.scenario.name;
        let csv = dir.join(format!("{name}.csv"));
        e.trace.write_csv(&csv)?;
        let figures = [
            plots::errors(dir, e)?,
            plots::positions(dir, e)?,
            plots::scenario_xy(dir, e)?,
        ];
        let failures = e.metrics.failures();
        let _ = writeln!(
            sections,
            "<section><h2 id=\"{name}\">{}</h2>\n<p>{}</p>\n<p>Source: <code>{}</code>. Time series: \
             <a href=\"{}\">{}</a>. Verdict: <b>{}</b>{}</p>",
            escape(&e.scenario.title),
            escape(&e.scenario.description),
            escape(&e.scenario.source),
            file_name(&csv),
            file_name(&csv),
            verdict(&e.metrics),
            if failures.is_empty() {
                String::new()
            } else {
                format!(": {}", escape(&failures.join("; ")))
            }
        );
        for f in &figures {
            let _ = writeln!(
                sections,
                "<a href=\"{0}\"><img src=\"{0}\" alt=\"{0}\"></a>",
                file_name(&f[0])
            );
        }
        sections.push_str("</section>\n");
    }
    let overview = [
        plots::paths_xy(dir, evaluations)?,
        plots::solve_times(dir, evaluations)?,
    ];
    let markdown = markdown_table(evaluations);
    write_file(&dir.join("metrics.md"), &markdown)?;
    let mut csv = String::new();
    let _ = writeln!(csv, "{}", COLUMNS.map(|c| format!("\"{}\"", c.0)).join(","));
    for e in evaluations {
        let _ = writeln!(csv, "{}", COLUMNS.map(|c| format!("\"{}\"", c.1(e))).join(","));
    }
    write_file(&dir.join("metrics.csv"), &csv)?;

    let mut table = String::from("<table>\n<tr>");
    for (name, _) in COLUMNS {
        let _ = write!(table, "<th>{}</th>", escape(name));
    }
    table.push_str("</tr>\n");
    for e in evaluations {
        let class = if e.metrics.passed() { "pass" } else { "fail" };
        let _ = write!(table, "<tr class=\"{class}\">");
        for (i, (_, cell)) in COLUMNS.iter().enumerate() {
            let text = escape(&cell(e));
            if i == 0 {
                let _ = write!(table, "<td><a href=\"#{0}\">{0}</a></td>", text);
            } else {
                let _ = write!(table, "<td>{text}</td>");
            }
        }
        table.push_str("</tr>\n");
    }
    table.push_str("</table>\n");
    let mut overview_html = String::new();
    for f in &overview {
        let _ = writeln!(
            overview_html,
            "<a href=\"{0}\"><img src=\"{0}\" alt=\"{0}\"></a>",
            file_name(&f[0])
        );
    }
    let comparison_html = comparison_html(dir, comparisons)?;
    let passed = evaluations.iter().filter(|e| e.metrics.passed()).count();
    let html = format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>nmpc-decomp: evaluation</title>
<style>
body {{ font-family: sans-serif; margin: 1.5em auto; max-width: 1400px; color: #222; }}
table {{ border-collapse: collapse; font-size: 0.85em; }}
th, td {{ border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }}
th {{ background: #eee; }}
tr.fail td:nth-child(2) {{ color: #b00; font-weight: bold; }}
tr.pass td:nth-child(2) {{ color: #070; }}
tr.comparison td:nth-child(2) {{ color: inherit; font-weight: normal; }}
tr.fail.comparison td:nth-child(3) {{ color: #b00; font-weight: bold; }}
tr.pass.comparison td:nth-child(3) {{ color: #070; }}
img {{ max-width: 49%; border: 1px solid #ddd; margin: 0.2em; }}
code {{ background: #f4f4f4; }}
</style></head><body>
<h1>Decomposed NMPC: the paper's evaluation (Sections 4.2–4.4)</h1>
<p>{passed} of {total} scenarios pass. Produced by <code>{command}</code>.
Clearances: wrist point to the widened sphere (radius + d_f + sqrt(a_e² + d_e²)), and tool tip to
the physical sphere; negative is inside. Violation cells: cycles (worst). Solve times are wall
times on this machine, every solve counted (a failed or cut one at its wall time). Timing
"real time": the configured deadline on, each solve's wall time spent on the simulated clock
(synchronous), or the background engine's solver thread run against the wall clock; a stop
after the first plan fails the scenario. "deterministic": the deadline off and solves taking no
time, for reproducible figures; not a real-time result. Worst reaction: the largest age of the
information a command came from (docs/scenarios.md).</p>
{table}
<p>Metrics as <a href="metrics.csv">CSV</a> and <a href="metrics.md">Markdown</a>.</p>
{comparison_html}
<h2>All scenarios</h2>
{overview_html}
{sections}
</body></html>
"#,
        total = evaluations.len(),
        command = escape(command),
    );
    let index = dir.join("index.html");
    write_file(&index, &html)?;
    Ok(index)
}
