//! libFuzzer target: configuration text (`cargo +nightly fuzz run config`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| nmpc_fuzz::config(data));
