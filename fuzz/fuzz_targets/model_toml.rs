//! Any bytes as a recall-model TOML file: an error or a model, never a panic or hang;
//! a model that parses also survives a round trip through `to_toml`.
#![no_main]

use clearsight::model::RecallModel;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(m) = RecallModel::from_toml_str(text, "fuzz.toml") {
        let again = RecallModel::from_toml_str(&m.to_toml(None), "round trip")
            .expect("a model's own TOML parses");
        assert_eq!(again.classes.len(), m.classes.len());
    }
});
