//! `nmpc-eval`: runs scenarios (placeholder).
fn main() {}
