//! The configuration files in `config/` say what they are (issue 17, item 12): `paper.toml` is
//! `Config::default()` with every key written out, and the others differ from it only where
//! their header says. The expected tables are serialised from the defaults, so a new setting or
//! a changed default fails here until the files are updated.

#![allow(clippy::unwrap_used)]

use nmpc_ocp::{Config, ControllerSettings};
use toml::{Table, Value};

fn defaults() -> Table {
    let c = ControllerSettings::default();
    let mut controller = Table::try_from(&c).unwrap();
    controller.insert(
        "nmpc".into(),
        Value::try_from(nmpc_ocp::ControllerMode::default()).unwrap(),
    );
    let mut t = Table::new();
    t.insert(
        "mode".into(),
        Value::try_from(nmpc_ocp::ExecutionMode::default()).unwrap(),
    );
    t.insert("controller".into(), Value::Table(controller));
    t.insert("ocp".into(), Value::Table(Table::try_from(c.ocp).unwrap()));
    t.insert("planner".into(), Value::Table(Table::try_from(c.planner).unwrap()));
    t
}

fn file(name: &str) -> (Table, Config) {
    let path = format!("{}/../../config/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    (toml::from_str(&text).unwrap(), Config::from_file(&path).unwrap())
}

fn assert_same(name: &str, got: &Table, want: &Table) {
    assert_eq!(
        got,
        want,
        "{name} differs from the defaults:\n--- file\n{}\n--- expected\n{}",
        toml::to_string(got).unwrap(),
        toml::to_string(want).unwrap()
    );
}

#[test]
fn paper_toml_is_the_default_configuration_key_by_key() {
    let (table, config) = file("paper.toml");
    assert_same("paper.toml", &table, &defaults());
    assert_eq!(config.controller, ControllerSettings::default());
    assert_eq!(config.mode, nmpc_ocp::ExecutionMode::default());
}

#[test]
fn background_and_deterministic_differ_only_where_they_say() {
    let mut want = defaults();
    want.insert("mode".into(), Value::String("background".into()));
    assert_same("background.toml", &file("background.toml").0, &want);

    let mut want = defaults();
    want.remove("mode");
    if let Some(Value::Table(c)) = want.get_mut("controller") {
        c.insert("solve_deadline".into(), Value::Float(f64::INFINITY));
    }
    let (table, config) = file("deterministic.toml");
    assert_same("deterministic.toml", &table, &want);
    assert_eq!(config.controller.solve_deadline, f64::INFINITY);

    let mut want = defaults();
    if let Some(Value::Table(o)) = want.get_mut("ocp") {
        o.insert("solver".into(), Value::String("sqp".into()));
        if let Some(Value::Table(sqp)) = o.get_mut("sqp") {
            sqp.insert("mode".into(), Value::String("rti".into()));
        }
    }
    let (table, config) = file("realtime.toml");
    assert_same("realtime.toml", &table, &want);
    assert_eq!(config.controller.ocp.solver, nmpc_ocp::SolverKind::Sqp);
    assert_eq!(config.controller.ocp.sqp.mode, nmpc_ocp::SqpMode::Rti);
}
