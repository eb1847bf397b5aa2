//! The tracking comparison of issue 7: one scenario run closed loop by the decomposed NMPC and by
//! both full 6-DOF baselines ([`Contender`]), with the same simulator, metrics and machine, in
//! one run.
//!
//! The full modes only replace the controller: `controller.nmpc = "full"` with
//! `ocp.formulation = "differential"` (the paper's full system, states `[p_e, ξ, q]`, eq. (4)) or
//! `"direct"` (states `q`, the pose by forward kinematics). Every other setting is the
//! scenario's. The comparison is informative: a full mode that fails a scenario is reported with
//! its failures, and the evaluation's verdict stays that of the decomposed scenarios.

use crate::Evaluation;
use crate::error::Result;
use crate::metrics::{Clearance, Violations};
use crate::report::{mm, verdict};
use crate::scenario::Scenario;
use nmpc_ocp::{ControllerMode, Formulation};
use std::fmt::Write as _;

/// The shipped scenario the evaluation runs with every contender by default: the paper's motion
/// without obstacles (4.2).
pub const DEFAULT_SCENARIOS: [&str; 2] = ["4.2-tracking", "4.3a-fixed-obstacles-lower-bound"];

/// The shipped scenarios the evaluation runs with the direct full controller only, by default:
/// none. (Before the split exact derivatives of `docs/full.md` the paper's full formulation took
/// 1.4 s per solve on 4.3 (a), and only the direct one ran it; now both take tens of ms.)
pub const DEFAULT_DIRECT_SCENARIOS: [&str; 0] = [];

/// A controller of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contender {
    /// The paper's decomposed NMPC, with the scenario's `ocp.formulation`.
    Decomposed,
    /// The paper's full system (`nmpc = "full"`, `formulation = "differential"`).
    FullPaper,
    /// The direct full system (`nmpc = "full"`, `formulation = "direct"`).
    FullDirect,
}

impl Contender {
    /// Every contender, in the order of the tables.
    pub const ALL: [Self; 3] = [Self::Decomposed, Self::FullPaper, Self::FullDirect];

    /// The label in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            Self::Decomposed => "decomposed",
            Self::FullPaper => "full (paper)",
            Self::FullDirect => "full (direct)",
        }
    }

    /// The contender that runs `scenario` as it is configured.
    pub fn of(scenario: &Scenario) -> Self {
        match (scenario.controller_mode, scenario.config.controller.ocp.formulation) {
            (ControllerMode::Decomposed, _) => Self::Decomposed,
            (ControllerMode::Full, Formulation::Differential) => Self::FullPaper,
            (ControllerMode::Full, Formulation::Direct) => Self::FullDirect,
        }
    }

    /// `scenario` with this contender as its controller; the decomposed one keeps the
    /// scenario's formulation.
    pub fn apply(self, scenario: &Scenario) -> Scenario {
        let mut s = scenario.clone();
        let ocp = &mut s.config.controller.ocp;
        match self {
            Self::Decomposed => s.controller_mode = ControllerMode::Decomposed,
            Self::FullPaper => {
                s.controller_mode = ControllerMode::Full;
                ocp.formulation = Formulation::Differential;
            }
            Self::FullDirect => {
                s.controller_mode = ControllerMode::Full;
                ocp.formulation = Formulation::Direct;
            }
        }
        s
    }
}

/// One scenario run by some or every [`Contender`].
#[derive(Debug, Clone)]
pub struct Comparison {
    /// One evaluation per contender run, in the order of [`Contender::ALL`].
    pub runs: Vec<(Contender, Evaluation)>,
    /// The contenders not run (listed as such in the tables).
    pub skipped: Vec<Contender>,
}

impl Comparison {
    /// Runs `scenario` with each of `contenders`. `done` is an evaluation of it that already ran
    /// (e.g. in the same evaluation) and is reused for its contender; `progress` is called
    /// before each new run with `None` and after it with the evaluation.
    ///
    /// # Errors
    /// As [`crate::simulation::run`]: a contender whose controller refuses the scenario or a
    /// step.
    pub fn run(
        scenario: &Scenario,
        done: Option<&Evaluation>,
        contenders: &[Contender],
        mut progress: impl FnMut(Contender, Option<&Evaluation>),
    ) -> Result<Self> {
        let mut runs = Vec::with_capacity(Contender::ALL.len());
        let mut skipped = Vec::new();
        for contender in Contender::ALL {
            if !contenders.contains(&contender) {
                skipped.push(contender);
                continue;
            }
            let reused = done.filter(|e| Contender::of(&e.scenario) == contender);
            let evaluation = match reused {
                Some(e) => e.clone(),
                None => {
                    progress(contender, None);
                    let e = Evaluation::run(&contender.apply(scenario))?;
                    progress(contender, Some(&e));
                    e
                }
            };
            runs.push((contender, evaluation));
        }
        Ok(Self { runs, skipped })
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        self.runs.first().map_or("", |r| r.1.scenario.name.as_str())
    }

    /// The evaluation of `contender`.
    pub fn get(&self, contender: Contender) -> Option<&Evaluation> {
        self.runs.iter().find(|r| r.0 == contender).map(|r| &r.1)
    }
}

/// The columns of the comparison table: header and the cell of one run.
type Column = (&'static str, fn(&Comparison, Contender, &Evaluation) -> String);

fn clearance(c: &Option<Clearance>) -> String {
    c.as_ref().map_or("–".into(), |c| format!("{:.1}", c.value * 1e3))
}

fn count(v: &Violations) -> String {
    v.count.to_string()
}

const COLUMNS: [Column; 11] = [
    ("scenario", |c, _, _| c.name().to_string()),
    ("controller", |_, k, _| k.label().to_string()),
    ("verdict", |_, _, e| verdict(&e.metrics)),
    ("pos. error max / RMS (mm)", |_, _, e| {
        format!(
            "{} / {}",
            mm(e.metrics.position_error_max),
            mm(e.metrics.position_error_rms)
        )
    }),
    ("pos. error final (mm)", |_, _, e| mm(e.metrics.position_error_final)),
    ("orient. error max / final", |_, _, e| {
        format!(
            "{:.2e} / {:.2e}",
            e.metrics.orientation_error_max, e.metrics.orientation_error_final
        )
    }),
    ("min clearance wrist (widened) / tool tip (mm)", |_, _, e| {
        format!(
            "{} / {}",
            clearance(&e.metrics.wrist_clearance),
            clearance(&e.metrics.tool_clearance)
        )
    }),
    (
        "violations: joint pos. / rates / band / spheres / collisions (cycles)",
        |_, _, e| {
            let m = &e.metrics;
            [m.joint_positions, m.joint_rates, m.band, m.spheres, m.collisions]
                .iter()
                .map(count)
                .collect::<Vec<_>>()
                .join(" / ")
        },
    ),
    ("solves (failed)", |_, _, e| {
        format!("{} ({})", e.metrics.solves.count, e.metrics.solves.failed)
    }),
    ("solve ms median / p99", |_, _, e| {
        let s = e.metrics.solves;
        format!("{:.2} / {:.2}", s.median * 1e3, s.p99 * 1e3)
    }),
    ("median / decomposed", |c, _, e| {
        c.get(Contender::Decomposed).map_or("–".into(), |d| {
            format!("{:.1}", e.metrics.solves.median / d.metrics.solves.median)
        })
    }),
];

/// The column headers.
pub fn headers() -> [&'static str; COLUMNS.len()] {
    COLUMNS.map(|c| c.0)
}

/// The table's rows of cells, one per scenario and contender; a contender not run has
/// "not run" as its verdict.
pub fn rows(comparisons: &[Comparison]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for c in comparisons {
        for k in Contender::ALL {
            if let Some(e) = c.get(k) {
                out.push(COLUMNS.iter().map(|col| col.1(c, k, e)).collect());
            } else if c.skipped.contains(&k) {
                let mut row = vec![c.name().to_string(), k.label().to_string(), "not run".to_string()];
                row.resize(COLUMNS.len(), "–".to_string());
                out.push(row);
            }
        }
    }
    out
}

/// The comparison table in Markdown, followed by the failures of every failing run.
pub fn markdown_table(comparisons: &[Comparison]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "| {} |", headers().join(" | "));
    let _ = writeln!(out, "|{}", "---|".repeat(COLUMNS.len()));
    for row in rows(comparisons) {
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }
    for c in comparisons {
        for (k, e) in &c.runs {
            for f in e.metrics.failures() {
                let _ = writeln!(out, "\n{} / {}: {f}", c.name(), k.label());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn each_contender_is_the_controller_it_configures() {
        let text = r#"
            name = "minimal"
            [start]
            joints = [0.0, 0.0, 1.5, 0.0, 1.0, 0.0]
            [goal]
            position = [0.780, 0.390, -0.405]
            rotation = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
            t_start = 0.5
            [ocp]
            formulation = "direct"
        "#;
        let s = Scenario::from_toml(text, Path::new(".")).unwrap();
        assert_eq!(Contender::of(&s), Contender::Decomposed);
        for k in Contender::ALL {
            let applied = k.apply(&s);
            assert_eq!(Contender::of(&applied), k);
            assert_eq!(applied.config.controller.cycle, s.config.controller.cycle);
        }
        // The decomposed contender keeps the scenario's formulation.
        let decomposed = Contender::Decomposed.apply(&Contender::FullPaper.apply(&s));
        assert_eq!(decomposed.controller_mode, ControllerMode::Decomposed);
        assert_eq!(decomposed.config.controller.ocp.formulation, Formulation::Differential);
        assert_eq!(Contender::FullPaper.apply(&s).controller_mode, ControllerMode::Full);
    }

    #[test]
    fn a_contender_not_run_is_a_row_saying_so() {
        let c = Comparison {
            runs: Vec::new(),
            skipped: vec![Contender::FullPaper],
        };
        let rows = rows(&[c]);
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0][1], "full (paper)");
        assert_eq!(rows[0][2], "not run");
        assert_eq!(rows[0].len(), headers().len());
    }
}
