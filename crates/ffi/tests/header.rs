//! The committed header carries the version of Cargo.toml, and declares every entry point.
//! (CI regenerates it with the pinned cbindgen and fails on any difference: ci/c-examples.sh.)

use std::ffi::CStr;

fn header() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../include/nmpc_decomp.h");
    std::fs::read_to_string(path).expect("include/nmpc_decomp.h")
}

fn define(header: &str, name: &str) -> u32 {
    let prefix = format!("#define {name} ");
    let line = header
        .lines()
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| panic!("{name} is not in the header"));
    line[prefix.len()..].trim().parse().expect("a number")
}

#[test]
fn version_macros_match_cargo_toml() {
    let h = header();
    let cargo: Vec<u32> = env!("CARGO_PKG_VERSION")
        .split('.')
        .map(|p| p.parse().expect("numeric version"))
        .collect();
    let macros = [
        define(&h, "NMPC_VERSION_MAJOR"),
        define(&h, "NMPC_VERSION_MINOR"),
        define(&h, "NMPC_VERSION_PATCH"),
    ];
    assert_eq!(macros.as_slice(), cargo.as_slice(), "header macros vs Cargo.toml");
    let rust = [
        nmpc_decomp::NMPC_VERSION_MAJOR,
        nmpc_decomp::NMPC_VERSION_MINOR,
        nmpc_decomp::NMPC_VERSION_PATCH,
    ];
    assert_eq!(rust.as_slice(), cargo.as_slice(), "Rust consts vs Cargo.toml");
    // SAFETY: nmpc_version returns a static NUL-terminated string.
    let version = unsafe { CStr::from_ptr(nmpc_decomp::nmpc_version()) };
    assert_eq!(version.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
}

#[test]
fn every_entry_point_and_flag_is_declared() {
    let h = header();
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/src/lib.rs")).unwrap();
    let mut names = Vec::new();
    let mut lines = src.lines();
    while let Some(line) = lines.next() {
        if line.contains("#[unsafe(no_mangle)]") {
            let decl = lines.next().unwrap();
            let name = decl.split("fn ").nth(1).unwrap().split('(').next().unwrap();
            names.push(name.to_string());
        }
    }
    assert!(names.len() >= 17, "{names:?}");
    for name in &names {
        assert!(h.contains(&format!("{name}(")), "{name} is not declared in the header");
    }
    assert_eq!(define(&h, "NMPC_FLAG_DEVIATION"), nmpc_ocp::flags::DEVIATION);
    assert_eq!(define(&h, "NMPC_FLAG_FALLBACK"), nmpc_ocp::flags::FALLBACK);
    assert!(h.contains("NMPC_ERR_NOT_RESET = 10,"));
}
