#![no_main]
//! Fuzz target `load_dbn`: see tests/fuzzing/mod.rs (shared with tests/mutation.rs).

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzzing/mod.rs"]
mod fuzzing;

fuzz_target!(|data: &[u8]| {
    fuzzing::run("load_dbn", data);
});
