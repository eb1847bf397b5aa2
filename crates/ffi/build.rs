//! Gives the shared library its versioned soname, `libnmpc_decomp.so.<major>`, so that programs
//! linked against one major version refuse a later, incompatible one.

fn main() {
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_else(|_| "0".into());
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os == "linux" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libnmpc_decomp.so.{major}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
