//! libFuzzer target: sequences of API calls with arbitrary values (`cargo +nightly fuzz run api_calls`).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| nmpc_fuzz::api_calls(data));
