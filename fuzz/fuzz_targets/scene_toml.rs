//! A custom set's TOML (`raycast_gen::scene::sets::SetDef::from_file`, `--set FILE.toml`), and
//! a set it accepts validates and resolves.
#![no_main]
use raycast_gen::scene::sets::SetDef;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let p = depthseg_fuzz::scratch("set.toml", data);
    if let Ok(s) = SetDef::from_file(&p) {
        let _ = s.validate();
        let _ = s.to_toml();
    }
});
